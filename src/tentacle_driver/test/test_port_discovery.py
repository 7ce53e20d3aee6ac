"""'auto' finds the Teensy by its USB id when udev's by-id links are missing (containers)."""

from __future__ import annotations

from serial.tools.list_ports_common import ListPortInfo

from tentacle_driver.serial_link import TEENSY_BY_ID, resolve_port


def port(device: str, vid: int | None, pid: int | None) -> ListPortInfo:
    info = ListPortInfo(device, skip_link_detection=True)
    info.vid, info.pid = vid, pid
    return info


def test_auto_takes_the_teensy_by_usb_id_and_nothing_else():
    listed = [port("/dev/ttyUSB0", 0x0403, 0x6001),  # an FTDI adapter
              port("/dev/ttyACM1", 0x16C0, 0x0483),
              port("/dev/ttyACM0", 0x16C0, 0x0483),
              port("/dev/ttyS0", None, None)]
    assert resolve_port("auto", listed) == "/dev/ttyACM0"


def test_auto_without_a_teensy_names_what_it_looked_for():
    assert resolve_port("auto", [port("/dev/ttyUSB0", 0x0403, 0x6001)]) == TEENSY_BY_ID


def test_a_named_port_is_used_as_given():
    assert resolve_port("/dev/ttyTeensy",
                        [port("/dev/ttyACM0", 0x16C0, 0x0483)]) == "/dev/ttyTeensy"
