import numpy as np
import pytest

from devices import glove5dt
from devices.errors import DeviceError, DeviceGone
from devices.sim.glove_usb import EmulatedGlove, GloveBackend, scripted_values
from tests.conftest import take_samples

PRODUCT_IDS = {
    0x0000: ("14U", "right", "wired"), 0x0001: ("14U", "left", "wired"),
    0x0002: ("14U", "right", "wireless-A"), 0x0003: ("14U", "left", "wireless-A"),
    0x0006: ("14U", "right", "wireless-B"), 0x0007: ("14U", "left", "wireless-B"),
    0x0010: ("5U", "right", "wired"), 0x0011: ("5U", "left", "wired"),
    0x0012: ("5U", "right", "wireless-A"), 0x0013: ("5U", "left", "wireless-A"),
    0x0016: ("5U", "right", "wireless-B"), 0x0017: ("5U", "left", "wireless-B"),
}


def read_n(glove, n):
    return [(device_time, report) for _, device_time, report in take_samples(glove, n)]


@pytest.mark.parametrize("pid", sorted(PRODUCT_IDS))
def test_every_product_id_and_sensor_layout_bit_for_bit(pid):
    backend = GloveBackend([EmulatedGlove(pid, rate=600.0)])
    (glove,) = glove5dt.find(backend)
    info = glove.info
    assert (info.model, info.hand, info.link) == PRODUCT_IDS[pid]
    # the SDK's glove-type numbers (devices.md): 3 DG5U USB, 10 DG14U USB; a wireless kit is the serial
    # wireless type, 2 DG5U and 9 DG14U
    assert info.sdk_type == {("5U", "wired"): 3, ("14U", "wired"): 10, ("5U", "w"): 2, ("14U", "w"): 9}[
        (info.model, "wired" if info.link == "wired" else "w")]
    glove.open()
    got = read_n(glove, 30)
    glove.close()
    values = glove5dt.decode(b"".join(r for _, r in got), info.model)
    expect = scripted_values(np.arange(30), pid)[:, list(info.channels)]
    assert values.shape == (30, 5 if info.model == "5U" else 14)
    np.testing.assert_array_equal(values, expect)
    assert [d for d, _ in got] == list(range(30))


def test_kernel_driver_detached_and_given_back_strings_and_ports():
    g = EmulatedGlove(0x0010, address=7)
    (glove,) = glove5dt.find(GloveBackend([g]))
    assert glove.device.product == "5DT Data Glove 5 Ultra" and glove.port == "usb:1:7"
    glove.open()
    assert not g.kernel_driver and g.claimed
    glove.close()
    assert g.kernel_driver and not g.claimed


def test_faults_are_counted_and_reading_goes_on():
    g = EmulatedGlove(0x0000, rate=600.0, faults={3: "short", 8: "stall", 12: "timeout", 20: "short"})
    (glove,) = glove5dt.find(GloveBackend([g]))
    glove.open()
    got = read_n(glove, 20)
    c = glove.counters
    assert (c.short_reads, c.stalls, c.timeouts) == (2, 1, 1)
    values = glove5dt.decode(b"".join(r for _, r in got), "14U")
    delivered = [i for i in range(24) if i not in (3, 12, 20)][:20]
    np.testing.assert_array_equal(values, scripted_values(np.array(delivered), 0x0000)[:, :14])


def test_unplug_raises_device_gone_and_the_glove_disappears():
    g = EmulatedGlove(0x0001, rate=600.0, faults={10: "unplug"})
    backend = GloveBackend([g, EmulatedGlove(0x0000, address=3)])
    gloves = glove5dt.find(backend)
    left = next(x for x in gloves if x.info.hand == "left")
    left.open()
    with pytest.raises(DeviceGone, match="disconnected"):
        read_n(left, 100)
    left.close()  # nothing to give back, no error
    assert [x.info.hand for x in glove5dt.find(backend)] == ["right"]


def test_report_id_byte_is_detected_and_stripped():
    g = EmulatedGlove(0x0011, rate=600.0, report_id=True)
    (glove,) = glove5dt.find(GloveBackend([g]))
    glove.open()
    got = read_n(glove, 5)
    assert glove.counters.report_id_byte
    np.testing.assert_array_equal(glove5dt.decode(b"".join(r for _, r in got), "5U"),
                                  scripted_values(np.arange(5), 0x0011)[:, list(glove5dt.SENSORS_5)])


def test_permission_denied_says_what_to_do():
    (glove,) = glove5dt.find(GloveBackend([EmulatedGlove(0x0000, access_denied=True)]))
    with pytest.raises(DeviceError, match="udev"):
        glove.open()


def test_the_emulated_glove_runs_at_75_hz_and_stops_on_request():
    g = EmulatedGlove(0x0000)
    (glove,) = glove5dt.find(GloveBackend([g]))
    glove.open()
    times = [host_ns for host_ns, _, _ in take_samples(glove, 40)]
    rate = (len(times) - 1) / ((times[-1] - times[0]) * 1e-9)
    assert 70 < rate < 80
