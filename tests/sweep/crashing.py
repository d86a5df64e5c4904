"""A task for the engine tests: doubles its input, and kills its worker process on 3."""
import os


def double_or_die(x: int) -> int:
    if x == 3:
        os._exit(3)
    return 2 * x
