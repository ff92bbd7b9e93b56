"""What rsl-rl prints while a runner is built, kept out of the training log.

rsl-rl 5.5's ``PPO.construct_algorithm`` prints ``"Actor Model: <repr>"`` and ``"Critic Model:
<repr>"`` (each network's ``nn.Module`` repr, a dozen lines or more; :data:`NETWORK_REPRS`) and
``resolve_obs_groups`` its "Resolved observation sets" block (:data:`OBS_SETS_BLOCK`).
:func:`filtered_stdout` removes such blocks from what is printed inside it and passes every other
line on; the runner hides the network reprs (it prints one line of parameter counts instead,
:func:`network_line`), ``train.py`` the observation-set block; ``print_block=true`` shows both.
Warnings and errors go to stderr and are never touched.
"""

from __future__ import annotations

import contextlib
import io
import re
import sys
from collections.abc import Iterator

import torch

OBS_SETS_BLOCK = re.compile(r"-{80}\nResolved observation sets: \n(?:\t .*\n)*-{80}\n")
# "<Role> Model: Name(" + the repr's indented lines + ")" (or a one-line repr): PPO's actor and
# critic, Distillation's student and teacher
NETWORK_REPRS = re.compile(r"^(?:Actor|Critic|Student|Teacher) Model: (?:.*\(\n(?:  .*\n)*\)|.*)\n", re.M)


@contextlib.contextmanager
def filtered_stdout(pattern: re.Pattern[str], active: bool = True) -> Iterator[None]:
    """Collect what is printed to stdout inside the block and pass it on without the matches of
    ``pattern`` when the block ends (``active`` False: no capture at all). On an error everything
    is passed on, unfiltered, before the error propagates."""
    if not active:
        yield
        return
    buf = io.StringIO()
    ok = False
    try:
        with contextlib.redirect_stdout(buf):
            yield
        ok = True
    finally:
        text = buf.getvalue()
        sys.stdout.write(pattern.sub("", text) if ok else text)
        sys.stdout.flush()


def parameter_count(module: torch.nn.Module) -> int:
    """Number of trainable and frozen parameter values of ``module`` (buffers not counted)."""
    return sum(p.numel() for p in module.parameters())


def network_line(actor: torch.nn.Module, critic: torch.nn.Module) -> str:
    """The runner's one line in place of rsl-rl's network reprs."""
    n_actor, n_critic = parameter_count(actor), parameter_count(critic)
    return f"[train] networks: actor {n_actor:,} parameters, critic {n_critic:,} parameters"
