"""The guest's idle polling around a run (maglab.rt.idle_poll): set for the run, the old value put back, refusals
stated, bad values refused; on files standing in for /sys/module/haltpoll/parameters/guest_halt_poll_ns and
/sys/devices/system/cpu/cpuidle/current_driver."""

import pytest

from maglab.rt.errors import RealTimeError
from maglab.rt.idle_poll import apply_halt_poll, read_halt_poll_ns, write_halt_poll_ns
from maglab.rt.runfile import load_run_file
from maglab.rt.runner import RunOptions


@pytest.fixture
def haltpoll(tmp_path):
    """A cpuidle driver file that says haltpoll."""
    driver = tmp_path / "current_driver"
    driver.write_text("haltpoll\n")
    return driver


def test_a_run_sets_the_polling_and_says_what_it_replaced(tmp_path, haltpoll):
    knob = tmp_path / "guest_halt_poll_ns"
    knob.write_text("0\n")
    restore, phrase = apply_halt_poll(1000.0, knob, haltpoll)
    assert read_halt_poll_ns(knob) == 1_000_000 and restore == 0
    assert phrase == "guest halt polling 1000 us for the run (was 0 us)"
    assert write_halt_poll_ns(restore, knob) is None and read_halt_poll_ns(knob) == 0


def test_unrequested_polling_is_left_and_reported(tmp_path, haltpoll):
    knob = tmp_path / "guest_halt_poll_ns"
    knob.write_text("200000\n")
    assert apply_halt_poll(None, knob, haltpoll) == (None, "guest halt polling 200 us (the machine's)")
    assert read_halt_poll_ns(knob) == 200_000


def test_without_the_haltpoll_driver_the_parameter_is_left_and_the_refusal_stated(tmp_path):
    """The parameter exists but no haltpoll driver idles the CPUs (this VM on some boots): nothing is written."""
    knob, driver = tmp_path / "guest_halt_poll_ns", tmp_path / "current_driver"
    knob.write_text("200000\n")
    driver.write_text("none\n")
    assert apply_halt_poll(1000.0, knob, driver) == (
        None, "no guest halt polling set (1000 us refused: the cpuidle driver is 'none', not haltpoll)")
    assert apply_halt_poll(None, knob, driver) == (None, "no guest halt polling (the cpuidle driver is 'none', "
                                                         "not haltpoll)")
    assert read_halt_poll_ns(knob) == 200_000


def test_a_machine_without_haltpoll_or_without_permission_says_so(tmp_path, haltpoll):
    missing = tmp_path / "absent"
    assert apply_halt_poll(1000.0, missing, haltpoll) == (None, "no guest halt polling set (1000 us refused: not a "
                                                                "haltpoll guest)")
    assert apply_halt_poll(None, missing, haltpoll) == (None, "")
    refusing = "/proc/self/oom_score"   # an integer nobody may write, root included: stands for a refused knob
    before = read_halt_poll_ns(refusing)
    restore, phrase = apply_halt_poll(1000.0, refusing, haltpoll)
    assert restore is None and phrase.startswith("no guest halt polling set (1000 us refused: ")
    assert phrase.endswith(f", {before / 1e3:g} us kept)")


@pytest.mark.parametrize("value", [-1.0, 2e5, float("nan")])
def test_bad_polling_times_are_refused(value):
    with pytest.raises(RealTimeError, match="halt_poll_us"):
        RunOptions(period_s=1e-3, n_cycles=10, halt_poll_us=value)


def test_the_run_file_takes_the_polling_time(tmp_path):
    run = tmp_path / "run.toml"
    run.write_text('[controller]\nscenario = "default-1khz"\n[run]\nduration_s = 0.1\n[timing]\nhalt_poll_us = 500\n')
    assert load_run_file(run).loop_options["halt_poll_us"] == 500.0
    run.write_text('[controller]\nscenario = "default-1khz"\n[timing]\nhalt_poll_us = -3\n')
    with pytest.raises(RealTimeError, match="timing.halt_poll_us"):
        load_run_file(run)
