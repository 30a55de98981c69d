import threading
import time

import numpy as np
import pytest
import serial

from devices import glove5dt_serial as gs
from tests.conftest import take_samples


def ultra(k, type_byte=0x02):
    return gs.pack_ultra(type_byte, 1, (np.arange(16) * 211 + 17 * k) % 4096)


def test_ultra_packing_round_trips_the_bit_layout():
    v = np.array([0, 4095, 1, 2048, 4094, 3, 77, 1234, 4000, 9, 10, 11, 2047, 2049, 5, 4093])
    assert np.array_equal(gs.unpack_ultra(gs.pack_ultra(0x12, 3, v)), v)


def test_ultra_parser_resynchronises_after_garbage_a_dropped_byte_and_a_bad_packet():
    good = [ultra(k) for k in range(6)]
    stream = (b"\x00\xff<<noise" + good[0] + good[1][:12] + good[1][13:]  # a dropped byte
              + good[2][:-1] + b"!"  # a bad packet (wrong end byte)
              + good[3] + b"garbage>" + good[4] + good[5])
    p = gs.UltraParser()
    out = []
    for i in range(0, len(stream), 7):  # arbitrary read boundaries
        out += p.feed(stream[i:i + 7])
    assert out == [good[0], good[3], good[4], good[5]]
    assert p.stats.bad_packets >= 2 and p.stats.garbage_bytes > 0


def dg5(values, cap=None):
    body = bytes([0x80, *values])
    return body + bytes([gs.dg5_checksum(body + b"\x00")]) + (bytes([cap]) if cap is not None else b"")


def test_dg5_checksum_and_capability_byte():
    a, b, c = dg5([1, 2, 3, 4, 5, 90, 180]), dg5([10, 20, 30, 40, 50, 0, 255]), dg5([9] * 7)
    bad = bytearray(c)
    bad[3] ^= 1
    p = gs.DG5Parser()
    out = p.feed(b"junk" + a + bytes(bad) + b + c + a)
    assert out == [a, b, c]
    assert p.stats.bad_packets == 1
    p2 = gs.DG5Parser()
    with_cap = [dg5([k] * 7, cap=0x03) for k in range(1, 5)]
    assert p2.feed(b"".join(with_cap)) == [x[:9] for x in with_cap[:3]]
    assert p2.capability_bytes == 3
    np.testing.assert_array_equal(gs.decode_packet(a, "dg5"), [1, 2, 3, 4, 5, 90, 180])


def test_dg16_skips_info_packets_and_drops_broken_ones():
    def pkt(k):
        return b"<D" + ((np.arange(16) + k) * 100).astype(">u2").tobytes() + b"\x00\x00"
    info = b"<I\x01\x01\x01\x00\x00"
    broken = pkt(2)[:20] + pkt(2)[21:]
    p = gs.DG16Parser()
    out = p.feed(pkt(0) + info + pkt(1) + broken + pkt(3) + pkt(4))
    assert out == [pkt(0), pkt(1), pkt(3)]  # pkt(4) waits for its successor to prove it whole
    np.testing.assert_array_equal(gs.decode_packet(pkt(1), "dg16"), (np.arange(16) + 1) * 100)


def test_serial_glove_reads_a_pyserial_port():
    port = serial.serial_for_url("loop://", timeout=0.05)
    packets = [ultra(k) for k in range(50)]

    def feed():
        for i, pk in enumerate(packets):
            port.write(pk if i != 20 else pk[:5])  # one packet cut short on the wire
            time.sleep(1 / 200)

    writer = threading.Thread(target=feed)
    glove = gs.SerialGlove(port, "ultra", "right")
    glove.open()
    writer.start()
    got = [packet for _, _, packet in take_samples(glove, 48)]
    writer.join()
    assert got == [p for i, p in enumerate(packets) if i != 20][:48]


def test_serial_twin_with_faults_through_the_real_driver():
    from devices.sim.glove_serial import SerialGloveTwin, packet

    for protocol in ("ultra", "dg5", "dg16"):
        twin = SerialGloveTwin(protocol, rate=400.0, faults={5: "garbage", 9: "drop-byte", 14: "bad"}).start()
        glove = gs.SerialGlove(twin.port, protocol, "right")
        glove.open()
        got = [pk for _, _, pk in take_samples(glove, 30)]
        twin.stop()
        # DG16 has no checksum: a packet counts as whole only if the next one follows at once,
        # so the packet just before the garbage is given up too
        sent = [i for i in twin.sent if not (protocol == "dg16" and i == 4)]
        expect = [packet(i, protocol) for i in sent][:30]
        assert got == expect, protocol
        assert glove.parser.stats.bad_packets >= 1 or protocol == "dg5", protocol


@pytest.mark.parametrize("protocol", ["ultra", "dg5", "dg16"])
def test_a_serial_glove_recorded_with_simulate_solves_into_a_moving_hand(protocol, tmp_path):
    """The real serial driver above the twin's loopback port, recorded by ``record
    --simulate``, solved by ``solve``: the right hand tracked throughout, its fingers
    curling as the scripted glove's sensors sweep (every protocol record accepts)."""
    import formats
    from formats import rotations as rot
    from tests.test_edges import mocap

    take = tmp_path / "take"
    r = mocap("record", "-o", take, "--simulate", "--glove", f"right=serial:/dev/ttyUSB9:{protocol}", "--duration", "2")
    assert r.returncode == 0, r.stderr
    r = mocap("solve", take, "-o", tmp_path / "t.usda")
    assert r.returncode == 0, r.stderr
    assert "skipped" not in r.stderr
    m = formats.read(tmp_path / "t.usda")
    hand = m.groups["hand_right"]
    assert (m.confidence[:, hand] == 1).all()
    index = m.skeleton.index("IndexMCPRight")
    curl = np.degrees(rot.angle(m.rotations[:, index]))
    assert np.ptp(curl) > 30, (protocol, np.ptp(curl))


def test_a_stream_solve_cannot_use_is_named(tmp_path):
    from formats import rawtake
    from tests.test_edges import mocap

    take = tmp_path / "take"
    assert mocap("record", "-o", take, "--simulate", "--glove", "right=usb", "--duration", "1").returncode == 0
    w = rawtake.StreamWriter(take / "lidar.stream", "lidar", "lidar-scan")
    for k in range(5):
        w.append(10 ** 9 + k, float(k), b"\0" * 16)
    w.close()
    r = mocap("solve", take, "-o", tmp_path / "t.bvh")
    assert r.returncode == 0 and "stream lidar skipped: its kind 'lidar-scan' is none this version solves" in r.stderr
