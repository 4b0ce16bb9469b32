"""Where an output came from: the workbench's version and the commit of its source tree.

Every JSON output carries :func:`provenance` (docs/interface.md); ``settings.json`` records
:func:`git_commit` beside a study's rows (workbench/studies/settings.py).
"""

from __future__ import annotations

import subprocess
from datetime import datetime, timezone
from functools import lru_cache
from pathlib import Path

from workbench import __version__


@lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The commit of the installed source tree, with ``+dirty`` where tracked files differ from it
    (the outputs of an edited tree are not that commit's: session 28's determinism probe found
    diagnoses run with a modified verdict.py recorded as the commit alone); None outside the
    workbench's own git checkout (an install inside another repository is not that repository's commit)."""
    here = Path(__file__).resolve().parent
    try:
        # the workbench's own repository only: an install (site-packages) inside a user's project repository
        # recorded that project's commit, and +dirty by the user's files (session 40's installation probe)
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=here, capture_output=True, text=True,
                             timeout=5)
        if top.returncode != 0 or Path(top.stdout.strip()).resolve() != here.parent:
            return None
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        commit = out.stdout.strip() or None if out.returncode == 0 else None
        if commit is None:
            return None
        st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                            capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + "+dirty" if st.returncode == 0 and st.stdout.strip() else commit


def provenance(case_sha256: str | None) -> dict:
    """What made an output: the workbench's version and commit, the case file's hash, the time, and where
    other distributions register plugins, their names and versions (``plugins``; registry.plugin_distributions)."""
    from workbench import registry

    out = {
        "workbench_version": __version__,
        "git_commit": git_commit(),
        "case_sha256": case_sha256,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    plugins = registry.plugin_distributions()
    if plugins:
        out["plugins"] = plugins
    return out
