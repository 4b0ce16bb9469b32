"""Make RICSAC-7's discrete alternatives: ricsac-7-alternatives.toml and ricsac-7-alt-*.toml.

    .venv/bin/python experiments/cases/measured/make_alternatives.py

The RICSAC table says "oblique, 60 deg" and gives each car's dx, dy with no frame. Three readings
it does not settle, each a discrete choice (docs/measured-data.md, "Discrete alternatives"):

- the 60 deg is the angle between the cars' axes with their headings 120 deg apart (the
  case's reading), or the angle between their paths (headings 60 deg apart);
- the Chevelle's front strikes the Pinto's right side (the Pinto heading -120 or -60 deg) or, the
  mirror image, its left side (+120 or +60 deg);
- dx, dy are in each car's own pre-impact axes (the case's reading) or in one global frame
  (x along the Chevelle's heading).

That makes eight members: the case (ricsac-7-nuisance.toml: 120 deg, right side, vehicle axes)
and seven alternatives, each generated here by `workbench import-table`'s code from the same
table row and specification with that geometry, then given the same nuisances as the case
(add_nuisances.py: contact point, normal, masses and yaw inertias free under priors). Equal
priors (1/8 each): the table gives no reason to prefer one reading, and the arguments in
vehicles.toml for the case's reading (closing speed, the signs of dy) assume the vehicle-axes
frame. Contact points of the alternatives: the lowest base-model chi-square (Gim, wls, the
priors; measured speeds not used) on a coarse grid of offsets per configuration, front -0.6,
0, 0.6 m on the Chevelle and -1.2 .. 0.6 m on the Pinto's side (the case's own came from
geometry_search.py's finer grid); the nuisance priors (sd 0.3 m, bounds +-0.9 m) then free them.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import tomli_w

from add_nuisances import nuisance_lines
from workbench.cases.case import load_case
from workbench.measured.import_table import import_test

HERE = Path(__file__).resolve().parent
TEST = "RICSAC-7"
#: name -> (Pinto heading deg, Pinto face struck, Chevelle front offset m, Pinto side offset m, frame)
ALTERNATIVES = {
    "axes-120-right-global": (-120.0, "right", 0.6, 0.6, "global"),
    "axes-120-left-vehicle": (120.0, "left", 0.0, 0.6, "vehicle"),
    "axes-120-left-global": (120.0, "left", -0.6, -0.6, "global"),
    "paths-60-right-vehicle": (-60.0, "right", 0.6, -1.2, "vehicle"),
    "paths-60-right-global": (-60.0, "right", 0.0, 0.6, "global"),
    "paths-60-left-vehicle": (60.0, "left", 0.6, -1.2, "vehicle"),
    "paths-60-left-global": (60.0, "left", -0.6, 0.0, "global"),
}
PRIOR = 1.0 / (len(ALTERNATIVES) + 1)


def with_nuisances(text: str, name: str, head: str) -> str:
    """The case text with add_nuisances.py's nuisance bounds and priors, renamed."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "c.toml"
        p.write_text(text, encoding="utf-8")
        case = load_case(p)
    params, priors = nuisance_lines(case)
    text = text.replace(f'name = "{case.name}"', f'name = "{name}"', 1)
    a = text.index("\n[priors]")
    end = text.find("\n[", a + 1)
    end = len(text) if end == -1 else end
    return (head + text[:a] + "\n# nuisances (add_nuisances.py)\n" + "\n".join(params) + "\n"
            + text[a:end].rstrip("\n") + "\n# nuisances (add_nuisances.py)\n" + "\n".join(priors) + "\n" + text[end:])


def main(out_dir: Path = HERE) -> None:
    import tempfile

    spec = tomllib.loads((HERE / "vehicles.toml").read_text(encoding="utf-8"))
    entries = []
    for name, (heading, face, o1, o2, frame) in ALTERNATIVES.items():
        t = dict(spec["tests"][TEST])
        reading = "axes" if name.startswith("axes") else "paths"
        t.update(heading_2_deg=heading, contact_1={"face": "front", "offset_m": o1},
                 contact_2={"face": face, "offset_m": o2},
                 geometry_notes=[
                     f"ALTERNATIVE {name} of ricsac-7-alternatives.toml (make_alternatives.py): the table's 60 deg read "
                     f"as the angle between the cars' {reading} (the Pinto heading {heading:+.0f} deg), the Chevelle's "
                     f"front into the Pinto's {face} side, the normal the inward normal of that side; contact "
                     f"{o1:+.1f} m left of the Chevelle's centre line and {o2:+.1f} m forward of the Pinto's CG (the "
                     "lowest base-model chi-square on make_alternatives.py's coarse grid; measured speeds not used)."])
        sp = dict(spec, tests=dict(spec["tests"], **{TEST: t}), defaults=dict(spec.get("defaults", {}),
                                                                               displacement_frame=frame))
        with tempfile.TemporaryDirectory() as tmp:
            spec_path = Path(tmp) / "vehicles.toml"
            spec_path.write_text(tomli_w.dumps(sp), encoding="utf-8")
            text = import_test(HERE / "ricsac-subset.csv", TEST, spec_path, None)
        head = (f"# ALTERNATIVE {name} of ricsac-7-alternatives.toml, made by make_alternatives.py (its docstring\n"
                "# says why); with the nuisances of add_nuisances.py. The import-table header below was written\n"
                "# for a temporary copy of the specification with this geometry.\n")
        out = out_dir / f"ricsac-7-alt-{name}.toml"
        out.write_text(with_nuisances(text, f"ricsac-7-{name}", head), encoding="utf-8")
        load_case(out)
        entries.append({"name": name, "case": out.name, "prior": PRIOR})
        print(f"wrote {out}")
    base = (HERE / "ricsac-7-nuisance.toml").read_text(encoding="utf-8")
    base = base.replace('name = "ricsac-7-nuisance"', 'name = "ricsac-7-alternatives"', 1)
    head = ("# DISCRETE ALTERNATIVES of ricsac-7-nuisance.toml, made by make_alternatives.py (its docstring gives\n"
            "# the readings and why): `workbench speed` profiles the choice among this case and the seven\n"
            f"# [[alternatives]] below (prior 1/{len(ALTERNATIVES) + 1} each; workbench/fit/alternatives.py).\n")
    alt = "".join(f'\n[[alternatives]]\nname = "{e["name"]}"\ncase = "{e["case"]}"\nprior = {e["prior"]:.6f}\n'
                  for e in entries)
    out = out_dir / "ricsac-7-alternatives.toml"
    out.write_text(head + base.rstrip("\n") + "\n" + alt, encoding="utf-8")
    case = load_case(out)
    assert math.isclose(case.own_prior, PRIOR, rel_tol=1e-5)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
