"""controllers.hal.native_hal: the firmware's HAL, native when it can be, the same either way."""

import pytest

from controllers import Firmware
from controllers.hal import NativeHal, native_hal
from tests.controllers.fake_hal import FakeRobot, run


def test_a_native_hal_is_used_as_it_is_and_any_other_is_called_through():
    from ubot_env.arena import Arena  # the simulator's SimHal is a NativeHal

    native = Arena(2).hals[0]
    assert isinstance(native, NativeHal) and native_hal(native) is native
    fake = FakeRobot()
    wrapped = native_hal(fake)
    assert isinstance(wrapped, NativeHal) and wrapped is not fake
    fake.ms = 1234
    assert wrapped.millis() == fake.millis()
    assert wrapped.read_encoders() == fake.read_encoders()
    wrapped.set_motor_duties(0.25, -0.5, 1.0)
    assert fake.duties == (0.25, -0.5, 1.0)
    wrapped.set_dribbler(0.5)
    assert fake.dribbler == 0.5
    fake.send(b"abc")
    assert wrapped.link_read() == b"abc"
    wrapped.link_write(b"xyz")
    assert fake.take_tx() == b"xyz"
    wrapped.fire_kicker(3)
    assert fake.kicks[-1] == (1234, 3)


def test_the_base_class_says_what_is_missing():
    with pytest.raises(NotImplementedError):
        NativeHal().read_encoders()


def test_the_firmware_runs_a_plain_hal_as_before():
    fake = FakeRobot()
    firmware = Firmware(fake)
    run(firmware, fake, 40)
    assert firmware.counters.overruns == 0 and fake.take_tx().startswith(b"#")
