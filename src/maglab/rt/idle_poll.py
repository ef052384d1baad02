"""The guest's idle polling, on KVM guests whose cpuidle driver is ``haltpoll``: how long an idle vCPU polls
before it halts (``guest_halt_poll_ns``, 0 on this project's 2-core VM).

A halted vCPU waits for the host to run it again when its timer fires. On that VM the wake-ups came late often
enough to make a 1 kHz loop miss deadlines and the hypervisor report seconds of steal time per minute; with the
vCPUs polling 1 ms before they halt, the same runs met the issue's timing target (docs/real-time.md, "Getting good
timing on Linux", docs/benchmarks.md (d)). Runs poll 10 ms by default, longer than a 100 Hz loop sleeps. The
setting is machine-wide: a run sets it and puts the old value back. It acts only while the haltpoll cpuidle
driver is in use: a boot of the same VM without a cpuidle driver ("none": idle is a plain HLT) still shows the
parameter, and a run then says that it did not set it.
"""

from pathlib import Path

HALT_POLL_PATH = Path("/sys/module/haltpoll/parameters/guest_halt_poll_ns")
IDLE_DRIVER_PATH = Path("/sys/devices/system/cpu/cpuidle/current_driver")


def idle_driver(path=IDLE_DRIVER_PATH):
    """The cpuidle driver in use ("haltpoll", "none", ...), or None when it cannot be read."""
    try:
        return Path(path).read_text().strip()
    except OSError:
        return None


def read_halt_poll_ns(path=HALT_POLL_PATH):
    """The guest's halt-polling time (ns), or None when this is not a haltpoll guest (or it cannot be read)."""
    try:
        return int(Path(path).read_text().strip())
    except (OSError, ValueError):
        return None


def write_halt_poll_ns(value_ns, path=HALT_POLL_PATH):
    """Set the guest's halt-polling time to ``value_ns`` (ns); None when done, else why not (a phrase)."""
    if read_halt_poll_ns(path) is None:
        return "not a haltpoll guest"
    try:
        Path(path).write_text(f"{int(value_ns)}\n")
    except OSError as error:
        return error.strerror or str(error)
    return None


def apply_halt_poll(halt_poll_us, path=HALT_POLL_PATH, driver_path=IDLE_DRIVER_PATH):
    """(the value to put back in ns or None, a phrase for the scheduling line). ``halt_poll_us`` None: leave the
    machine's setting (and say what it is)."""
    current = read_halt_poll_ns(path)
    driver = idle_driver(driver_path)
    if current is not None and driver != "haltpoll":
        what = f"the cpuidle driver is {driver!r}, not haltpoll"
        return None, (f"no guest halt polling ({what})" if halt_poll_us is None else
                      f"no guest halt polling set ({halt_poll_us:g} us refused: {what})")
    if halt_poll_us is None:
        return None, ("" if current is None else f"guest halt polling {current / 1e3:g} us (the machine's)")
    refused = write_halt_poll_ns(round(halt_poll_us * 1e3), path)
    if refused is not None:
        was = "" if current is None else f", {current / 1e3:g} us kept"
        return None, f"no guest halt polling set ({halt_poll_us:g} us refused: {refused}{was})"
    return current, f"guest halt polling {halt_poll_us:g} us for the run (was {current / 1e3:g} us)"
