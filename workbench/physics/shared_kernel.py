"""Which compiled kernel serves a list of effects: one kernel per tyre model shared by every registered effect.

Kept apart from :mod:`workbench.physics.simulation` (which compiles and calls the kernels) as the
policy it is: which hooks a kernel holds, and which of them a run switches on. simulation
re-exports these names.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from workbench.physics.specialise import fingerprint

#: hooks that simulation._hooks_flat calls in one function; a longer list is chained (simulation._hooks_step)
MAX_FLAT_HOOKS = 12


@lru_cache(maxsize=None)
def _registered_effects() -> tuple:
    """Every registered effect the cache can key, in registry (name) order, leaving out any that fails to
    load (it is reported where a case uses it; one broken third-party effect made every case with a
    built-in effect fail, all effects sharing this kernel)."""
    from workbench import registry  # here: the registry's plugins import this package

    effects = []
    try:
        for name in registry.names("effects"):
            try:
                effects.append(registry.load("effects", name))
            except Exception:  # noqa: BLE001 - said where it is used
                continue
    except Exception:  # noqa: BLE001 - the entry points themselves unreadable: said by the command
        return ()
    effects = tuple(effects)
    if fingerprint(tuple(e.hook for e in effects)) is None:
        effects = tuple(e for e in effects if fingerprint((e.hook,)) is not None)
    return effects


def kernel_plan(effects) -> tuple[tuple, np.ndarray | None]:
    """The effect list whose kernel serves ``effects``, and where each of them sits in it.

    Why: a kernel compiled per effect list costs a compilation (several seconds) for every
    list a diagnosis tries, in every fresh installation. So registered effects, each at
    most once and in registry order, share one kernel per tyre model that holds every
    registered effect's hook; the hooks of effects not asked for are switched off per run
    (``eon`` 0), and a switched-off hook is skipped, so the numbers are those of a kernel
    compiled for ``effects`` alone: the same hooks run in the same order on the same
    parameters. An effect counts as registered when its hook is a registered effect's (a
    copy of a plugin with other bounds shares the kernel). Any other list (a
    repeated effect, another order, a hook not in the registry) gets a kernel of its own,
    its hooks run in its order. Returns
    ``(effects, None)`` then, else ``(registered effects, positions)``.
    """
    effects = tuple(effects)
    if not effects:
        return effects, None
    registered = _registered_effects()
    if len(registered) > MAX_FLAT_HOOKS:  # switched-off hooks would be chained calls: slower than a compilation
        return effects, None
    pos = []
    for e in effects:
        k = next((i for i, r in enumerate(registered) if r.hook is e.hook), None)  # a kernel is its hooks
        if k is None or (pos and k <= pos[-1]):
            return effects, None
        pos.append(k)
    return registered, np.asarray(pos, dtype=np.int64)


def spread_switches(positions, n_hooks: int, on: np.ndarray, off: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``on`` (rows, n) and ``off`` (n,) of a plan's effects as the shared kernel's (rows, n_hooks), (n_hooks,)."""
    on = np.atleast_2d(on)
    wide_on = np.zeros((on.shape[0], n_hooks))
    wide_on[:, positions] = on
    wide_off = np.zeros(n_hooks, dtype=np.int64)
    wide_off[positions] = off
    return np.ascontiguousarray(wide_on), wide_off
