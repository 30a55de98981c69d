"""OSC 1.0 packets: ours decoded by python-osc, python-osc's decoded by ours, and packets
that break one rule of the specification each refused."""

import struct

import pytest
from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message_builder import OscMessageBuilder
from pythonosc.osc_packet import OscPacket

from devices.osc import OscError, bundle, decode, message


def built(address, *args):
    b = OscMessageBuilder(address=address)
    for a in args:
        b.add_arg(a)
    return b.build()


def theirs(address, *args):
    return built(address, *args).dgram


def test_our_packets_and_python_oscs_read_the_same_both_ways():
    ours = bundle([message("/VMC/Ext/Bone/Pos", "Hips", 0.5, 1.0, -2.0, 0.0, 0.0, 0.0, 1.0), message("/VMC/Ext/OK", 1)])
    read = [(m.message.address, m.message.params) for m in OscPacket(ours).messages]
    assert read == [("/VMC/Ext/Bone/Pos", ["Hips", 0.5, 1.0, -2.0, 0.0, 0.0, 0.0, 1.0]), ("/VMC/Ext/OK", [1])]
    pack = OscBundleBuilder(IMMEDIATELY)
    pack.add_content(built("/VMC/Ext/T"))
    pack.add_content(built("/VMC/Ext/Blend/Val", "Blink", 0.25))
    assert decode(pack.build().dgram) == [("/VMC/Ext/T", []), ("/VMC/Ext/Blend/Val", ["Blink", 0.25])]
    assert decode(theirs("/a", True, False, 3, "x")) == [("/a", [True, False, 3, "x"])]


good = theirs("/VMC/Ext/Blend/Val", "Blink", 0.25)


@pytest.mark.parametrize("packet, what", [
    (good[:-4], "ends before its f argument"),
    (good + b"\0\0\0\0", "after the last argument"),
    (good[:-1], "a size a multiple of 4"),
    (b"/VMC\0\0\0\0,x\0\0", "type tag 'x'"),
    (b"#bundle\0" + bytes(8) + struct.pack(">i", 6) + good[:6], "of size 6"),
    (b"#bundle\0" + bytes(8) + struct.pack(">i", len(good) + 4) + good, "bytes left"),
    (b"#bundle\0" + bytes(4), "shorter than its header"),
    (b"VMC\0", "an address starting with /"),
    (b"/abc", "without its NUL"),
])
def test_a_packet_that_breaks_a_rule_is_refused_saying_which(packet, what):
    with pytest.raises(OscError, match=what.replace("(", r"\(").replace("'", ".")):
        decode(packet)


def test_bundles_nested_too_deep_are_refused():
    packet = message("/a", 1)
    for _ in range(10):
        packet = bundle([packet])
    with pytest.raises(OscError, match="nested more than 8"):
        decode(packet)
    for _ in range(3):
        shallow = bundle([message("/a", 1)])
    assert decode(bundle([shallow])) == [("/a", [1])]
