"""The I/O edge (gaiacbp.io): the memory guard that refuses work which would not fit."""

import pytest

from gaiacbp.io import MEMORY_FRACTION, InputError, check_memory, machine_memory_bytes


def test_machine_memory_is_known():
    """Physical memory (or the container's limit) is found on Linux, and is plausible."""
    total = machine_memory_bytes()
    assert total is not None and 2**28 < total < 2**50


def test_check_memory_threshold():
    total = machine_memory_bytes()
    check_memory(0.9 * MEMORY_FRACTION * total, "the work", "section.key = 1")  # passes
    with pytest.raises(InputError) as exc:
        check_memory(1.1 * MEMORY_FRACTION * total, "the work would draw 5 things",
                     "section.key = 2")
    msg = str(exc.value)
    assert "\n" not in msg and msg.strip() == msg
    for part in ("section.key = 2", "the work would draw 5 things", "of memory", "this machine's"):
        assert part in msg, (part, msg)
