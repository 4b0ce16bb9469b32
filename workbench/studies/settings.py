"""The settings a study's rows were made with, kept beside them, so that rows made under other settings are never mixed.

A study (``run``, ``effects-study``, ``mismatch-study``) appends one row per finished run to
``DIR/runs.csv`` and, on resuming, runs only what is not there yet. A row is known by its
task's identity (case, tyre model, seed, ...), not by every setting that made it: changing the
noise, the objective, the budget, a mismatch's value under the same label or a case file's
contents and resuming into the same folder kept the old rows as the new study's and pooled them
in its tables, with exit 0 (session 26's probes). Now the first run writes ``DIR/settings.json``
(the command, the study's settings as loaded, and the sha256 of every file they name), and a
run that would add rows to a runs.csv made under other settings is exit 2, naming what differs.

What counts as a setting is each study's choice (:func:`check_and_record`'s ``settings``): every
value that changes a row without being part of its identity, labelled entries (mismatches, effect
sizes) as dicts by label. What only enumerates tasks may grow (more seeds, another case, another
labelled entry): those rows are new; a value that changes, or an entry or file that goes, is refused.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from workbench import __version__, io, registry
from workbench.errors import InputError, Problem, warn

SETTINGS = "settings.json"


def file_hashes(paths, base: Path) -> dict[str, str]:
    """The sha256 of each file, and of the trajectory file, alternatives and vehicle table a case
    among them reads (part of the case), by its path relative to ``base`` (the study file's
    folder: a repository moved with its results keeps its keys)."""
    import os
    import tomllib

    out = {}
    for p in map(Path, paths):
        if not p.is_file():
            continue
        out[os.path.relpath(p, base)] = hashlib.sha256(p.read_bytes()).hexdigest()
        if p.suffix == ".toml":   # the files a case reads are part of it: its trajectory and alternatives
            try:
                d = tomllib.loads(p.read_text(encoding="utf-8-sig"))
            except (ValueError, OSError):
                d = {}
            traj = d.get("observations", {}).get("trajectory") if isinstance(d.get("observations"), dict) else None
            named = [traj.get("file")] if isinstance(traj, dict) else []
            alts = d.get("alternatives")
            named += [a.get("case") for a in alts if isinstance(a, dict)] if isinstance(alts, list) else []
            out.update(file_hashes([p.parent / f for f in named if isinstance(f, str) and p.parent / f != p], base))
            # the vehicle table a case's `spec = "NAME"` reads (its own or the shipped one): a mass changed
            # there mixed old and new rows in one table after --resume (session 28's determinism probe)
            vehicles = d.get("vehicles")
            if isinstance(vehicles, list) and any(isinstance(v, dict) and "spec" in v for v in vehicles):
                from workbench.cases.vehicle_table import DEFAULT_TABLE

                given = d.get("vehicle_table")
                table = p.parent / given if isinstance(given, str) else DEFAULT_TABLE
                if table.is_file():
                    out[os.path.relpath(table, base)] = hashlib.sha256(table.read_bytes()).hexdigest()
    return out


#: where a key only the new record has is growth (its rows are new: another case file), not a change
GROWTH = (("files",),)


def differences(old: dict, new: dict, prefix: str = "", growth=GROWTH, path: tuple = ()) -> list[str]:
    """The dotted keys whose values differ between two records, or that one of them lacks. A key
    only ``new`` has is growth, not a change, in a table whose path of keys matches one of
    ``growth`` (tuples of keys, ``"*"`` any one key: a labelled mismatch, an effect's size, a case
    file: its rows are new); anywhere else it is a change (session 29's probe: an option left at its
    default, then set, counted as growth, and the rows made before were pooled with the new)."""
    out = []
    for k in sorted(old):
        a, b = old[k], new.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += differences(a, b, f"{prefix}{k}.", growth, path + (k,))
        elif k not in new or a != b:
            out.append(f"{prefix}{k}")
    grows = any(len(g) == len(path) and all(p in ("*", q) for p, q in zip(g, path)) for g in growth)
    if not grows:
        out += [f"{prefix}{k}" for k in sorted(set(new) - set(old))]
    return out


def check_and_record(out_dir: Path, command: str, settings: dict, files=(), base: Path = Path("."), *, rows: bool,
                     restart: bool = False, key: str = "--out", rows_file: str = "runs.csv",
                     growth: tuple[tuple[str, ...], ...] = (), force_starts_over: bool = False,
                     canonical=None, study: dict | None = None) -> None:
    """Before a study adds rows to ``out_dir/runs.csv``: InputError if the rows there (``rows``: it
    holds any) were made with other ``settings`` (each study's own: every value that changes a row
    without being part of its identity, labelled entries as dicts by label) or other contents of
    ``files`` (case files, by their path from ``base``, the study file's folder; ``growth``: the
    study's tables, as paths of keys under ``settings``, where a new key is new rows); then
    ``settings.json`` records these. ``restart``: runs.csv is being replaced (``--force``), so nothing
    is compared (``force_starts_over``: the command's ``--force`` does that, and the refusal says so;
    elsewhere it says to move the rows away; ``canonical``: a function that writes an older record's
    settings as this version writes them, applied before comparing). Rows with no settings.json (made before it
    was written) are compared with nothing, and recorded from now on. The code that made the rows
    (version and git commit) is recorded too, and so is ``study`` (the study's name and file, where given);
    a resume by other code, or by a study of another name, is a warning, not a refusal."""
    new = json.loads(json.dumps({"command": command, "settings": settings, "files": file_hashes(files, base)},
                                sort_keys=True, default=str))
    path = out_dir / SETTINGS
    old = None
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = None
        if not (isinstance(old, dict) and {"command", "settings", "files"} <= set(old)):
            raise InputError(f"{path} exists and was not written by workbench; not replacing it (move it away)",
                             key=key)
    if rows and not restart and old is not None:
        if canonical is not None and isinstance(old.get("settings"), dict):
            old = {**old, "settings": canonical(old["settings"])}
        changed = differences({k: v for k, v in old.items() if k != "code"}, new,
                              growth=GROWTH + tuple(("settings", *g) for g in growth))
        if changed:
            # a file the rows read that this run does not: its name or place changed (or it was dropped)
            gone = {c for c in changed if c.startswith("files.") and c[len("files."):] not in new["files"]}
            shown = ", ".join(c.removeprefix("settings.") + (" (not read now: renamed or moved?)" if c in gone else "")
                              for c in changed[:8]) + (" ..." if len(changed) > 8 else "")
            verb = "differs" if len(changed) == 1 else "differ"
            raise InputError(f"{out_dir / rows_file} holds rows made with other settings ({shown} {verb} from "
                             f"{path.name}); adding to them would mix the two in one table: choose another "
                             f"--out, or start over ({'--force' if force_starts_over else f'move {rows_file} away'})",
                             key=key)
    code = {"workbench_version": __version__, "git_commit": io.git_commit()}
    plugins = registry.plugin_distributions()
    if plugins:   # (absent where there are none: a record without plugins compares equal to an older one)
        code["plugins"] = plugins
    was_code = {k: v for k, v in (old.get("code") or {}).items() if k != "study"} if isinstance(old, dict) else {}
    if rows and not restart and old is not None and old.get("code") is not None and was_code != code:
        # said, not refused: a resume across a code change is often wanted (a fix that does not touch these
        # rows), but nothing recorded it and rows of two versions were pooled without a word (session 28)
        was = old["code"]
        plug = lambda c: ", ".join(f"{n} {v}" for n, v in (c.get("plugins") or {}).items()) or "none"  # noqa: E731
        said = "" if was.get("plugins") == code.get("plugins") else \
            f" (third-party plugins: {plug(was)} there, {plug(code)} here)"
        warn(f"{out_dir / rows_file} holds rows made by workbench {was.get('workbench_version')} at commit "
             f"{was.get('git_commit') or '?'}; these are made by {code['workbench_version']} at "
             f"{code['git_commit'] or '?'}{said}: the tables will pool the two (start over with --force, or "
             "choose another --out, to keep them apart)")
    # (under "code", which no version compares: a key of its own refused every older version's resume, the review)
    was_study = (old.get("code") or {}).get("study") if isinstance(old, dict) else None
    if rows and not restart and study and isinstance(was_study, dict) and was_study.get("name") != study.get("name"):
        # (session 39's probe: another experiment resumed into the folder; its rows were pooled and every figure
        # took its title, without a word)
        warn(f"{out_dir / rows_file} holds rows of {was_study.get('name')!r} ({was_study.get('file')}); these are "
             f"of {study.get('name')!r} ({study.get('file')}): the tables pool the two and the figures take this "
             "one's title (choose another --out to keep them apart)")
    if old is not None and rows and not restart:
        # growth is kept: the record holds every labelled entry and file the rows were made with
        new = _merged(old, new)
    new["code"] = {**code, **({"study": study} if study else {})}   # the latest rows' code and study: never a refusal
    io.write_json(path, new)


def recorded_by(out_dir: Path, command: str) -> bool:
    """Whether the folder's settings.json says ``command`` made its rows (a runs.csv of an older
    version's columns is still that command's own: session 33's review)."""
    try:
        return json.loads((Path(out_dir) / SETTINGS).read_text(encoding="utf-8")).get("command") == command
    except (OSError, ValueError, AttributeError):
        return False


def _merged(old: dict, new: dict) -> dict:
    out = dict(old)
    for k, v in new.items():
        out[k] = _merged(old[k], v) if isinstance(v, dict) and isinstance(old.get(k), dict) else v
    return out


def effects_study_settings(study: dict) -> dict:
    """``effects-study``'s row settings (workbench/loop/effects_study.py): the fit's settings and each
    effect size's parameters, by effect, scenario and label."""
    fit = {k: study.get(k) for k in ("tire_model", "estimator", "max_evals", "rate_hz", "threshold")}
    return effects_study_canonical({"fit": fit,
                                    "sizes": {f"{e['name']} @ {e['scenario']}": dict(e["sizes"])
                                              for e in study["effects"]}})


def effects_study_canonical(settings: dict) -> dict:
    """effects-study's settings with the default threshold written out recorded as left out (null), the
    form settings.json had for the study as shipped. Applied to this run's settings and to an older
    record's (check_and_record's ``canonical``): ``threshold = 2.0`` was refused as other settings than
    no threshold (session 31's probe), and a folder an earlier version made with ``threshold = 2.0``
    (recorded as 2.0) must still resume."""
    from workbench.loop.verdict import DELTA_BIC_THRESHOLD

    fit = settings.get("fit")
    if isinstance(fit, dict) and fit.get("threshold") == DELTA_BIC_THRESHOLD:
        settings = {**settings, "fit": {**fit, "threshold": None}}
    return settings


#: effects-study's tables where a new key is new rows (check_and_record's ``growth``): another
#: effect at a scenario, another size of one
EFFECTS_STUDY_GROWTH = (("sizes",), ("sizes", "*"))


def dotted_options(options: dict, run: list[str], file: str = "") -> dict:
    """``[estimator_options.scipy.nelder_mead]``, the natural TOML for an estimator with a dot in its
    name (17 of the 20 registered), is a table ``scipy`` holding ``nelder_mead``: read here as the
    options of ``scipy.nelder_mead`` (it was "options for an estimator the experiment does not run";
    the quoted form ``[estimator_options."scipy.nelder_mead"]`` is the same). A table of tables is
    never one estimator's options (they are numbers), so it is read so whatever its names (a typo is
    then named in full by the checks, with a suggestion); one estimator given in both forms is exit 2
    (which would win was the order of the file's lines)."""
    out, twice = {}, []
    for name, v in options.items():
        if name not in run and isinstance(v, dict) and v and all(isinstance(x, dict) for x in v.values()):
            flat = {f"{name}.{k}": x for k, x in v.items()}
        else:
            flat = {name: v}
        twice += [n for n in flat if n in out]
        out.update(flat)
    if twice:
        raise InputError([Problem(file, f"estimator_options.{n}", "given twice, as [estimator_options.A.B] and as "
                                  '[estimator_options."A.B"]: give the options once') for n in twice])
    return out


def estimator_option_problems(options: dict, run: list[str], file: str, dims) -> list[Problem]:
    """What is wrong with an experiment's ``[estimator_options]`` (after :func:`dotted_options`),
    before any run: options of an estimator it does not run, and every value the estimator would
    refuse for any of its cases' numbers of unknowns ``dims`` (estimators.option_problems). A value
    refused only once the run began failed after earlier estimators' rows and settings.json were
    written, and the corrected file was then refused by --resume (sessions 31 and 33's probes)."""
    from estimators import option_problems
    from workbench import registry
    from workbench.cases.schema import near

    out = []
    for name, opts in options.items():
        if name not in run:
            out.append(Problem(file, f"estimator_options.{name}", "options for an estimator the experiment "
                               "does not run" + near(name, run, "its estimators")))
        elif not isinstance(opts, dict):
            out.append(Problem(file, f"estimator_options.{name}", "must be a table of option = value"))
        elif name in registry.names("estimators"):
            out += [Problem(file, f"estimator_options.{q.key}", q.message)
                    for q in option_problems(name, registry.load("estimators", name), opts, dims)]
    return out


def recorded_options(name: str, given: dict) -> dict:
    """An estimator's options as settings.json records them: the keys given, each at the value the
    estimator resolves it to (its ``check_options``, else the declared options). Why: NLopt's MLSL takes
    ``local_solver = 1``, ``"sbplx"`` and ``"LN_SBPLX"`` for one setting, with identical rows, and a
    resume with another spelling was refused as other settings (session 38's probe). Only the keys
    given: one given on a resume that the first run left at its default is still a change."""
    from estimators._common import resolve_options
    from workbench import registry

    if not given or name not in registry.names("estimators"):
        return dict(given)
    est = registry.load("estimators", name)
    try:
        resolved = est.check_options(dict(given), None) if hasattr(est, "check_options") else \
            resolve_options(name, est.options, given)
    except InputError:   # (refused values are reported by estimator_option_problems before this)
        return dict(given)
    return {k: resolved.get(k, v) for k, v in given.items()}


def run_canonical(settings: dict) -> dict:
    """An older settings.json's `run` settings as this version records them (check_and_record's
    ``canonical``): estimator options recorded as written before session 38 ("sbplx") compared as
    resolved, so a folder made then still resumes with its own experiment file."""
    opts = settings.get("estimator_options")
    if not isinstance(opts, dict):
        return settings
    return {**settings, "estimator_options": {e: recorded_options(e, o) if isinstance(o, dict) else o
                                              for e, o in opts.items()}}
