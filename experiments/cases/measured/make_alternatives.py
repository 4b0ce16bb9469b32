"""Make the RICSAC cases' discrete alternatives: ricsac-N-alternatives.toml and alternatives/*.toml.

    .venv/bin/python experiments/cases/measured/make_alternatives.py

The RICSAC table gives a test type, an angle, each car's dx, dy with no frame, and no survey
accuracy. The readings it does not settle are discrete choices (docs/measured-data.md,
"Discrete alternatives"):

- configuration. RICSAC-7 ("oblique, 60 deg"): the 60 deg is the angle between the cars' axes
  with their headings 120 deg apart (the case's reading) or the angle between their paths
  (headings 60 deg apart); the Chevelle's front strikes the Pinto's right side (the Pinto heading
  -120 or -60 deg) or, the mirror image, its left side (+120 or +60 deg). RICSAC-3 ("collinear,
  10 deg"): the Pinto heading 10 deg clockwise of the Torino, struck at its left rear (the case's
  reading), or the mirror image;
- frame: dx, dy in each car's own pre-impact axes (the case's reading) or in one global frame
  (x along vehicle 1's heading);
- rest-position sigmas: the table's last digit (0.1 ft, 1 deg: the case's), 3 x (0.3 ft, 3 deg:
  a careful tape survey) or 10 x (1 ft, 10 deg: positions read off a scale diagram). The
  members' likelihoods carry the sigmas' normalisation, so a looser survey is not preferred for
  its smaller chi-square alone (workbench/fit/alternatives.py).

Every combination is a member: RICSAC-7 4 x 2 x 3 = 24, RICSAC-3 2 x 2 x 3 = 12, the case itself
(ricsac-N-nuisance.toml) one of them, each generated here by `workbench import-table`'s code
from the same table row and specification with that reading, then given the same nuisances as
the case (add_nuisances.py: contact point, normal, masses and yaw inertias free under priors).
Equal priors: the table gives no reason to prefer one reading, and the arguments in
vehicles.toml for the case's reading (closing speed, the signs of dy) assume the vehicle-axes
frame. Contact points of the other configurations: the lowest base-model chi-square (Gim, wls,
the priors, sigmas x 1; measured speeds not used) on a coarse grid of offsets per configuration
and frame (RICSAC-7: front -0.6, 0, 0.6 m on the Chevelle, -1.2 .. 0.6 m on the Pinto's side;
the case's own came from geometry_search.py's finer grid; RICSAC-3's mirror image mirrors the
case's offsets); the nuisance priors (sd 0.3 m, bounds +-0.9 m) then free them.
"""

from __future__ import annotations

import tempfile
import tomllib
from pathlib import Path

import tomli_w

from add_nuisances import nuisance_lines
from workbench.cases.case import load_case
from workbench.measured.import_table import import_test

HERE = Path(__file__).resolve().parent
SUB = "alternatives"
#: test -> configuration name -> (vehicle 2 heading deg, face 1, offset 1 m, face 2, offset 2 m, frame);
#: the first entry is the case's own reading
CONFIGURATIONS = {
    "RICSAC-7": {
        "axes-120-right-vehicle": (-120.0, "front", 0.6, "right", -0.6, "vehicle"),
        "axes-120-right-global": (-120.0, "front", 0.6, "right", 0.6, "global"),
        "axes-120-left-vehicle": (120.0, "front", 0.0, "left", 0.6, "vehicle"),
        "axes-120-left-global": (120.0, "front", -0.6, "left", -0.6, "global"),
        "paths-60-right-vehicle": (-60.0, "front", 0.6, "right", -1.2, "vehicle"),
        "paths-60-right-global": (-60.0, "front", 0.0, "right", 0.6, "global"),
        "paths-60-left-vehicle": (60.0, "front", 0.6, "left", -1.2, "vehicle"),
        "paths-60-left-global": (60.0, "front", -0.6, "left", 0.0, "global"),
    },
    "RICSAC-3": {
        "cw-10-vehicle": (-10.0, "front", -0.45, "rear", 0.45, "vehicle"),
        "cw-10-global": (-10.0, "front", -0.45, "rear", 0.45, "global"),
        "ccw-10-vehicle": (10.0, "front", 0.45, "rear", -0.45, "vehicle"),
        "ccw-10-global": (10.0, "front", 0.45, "rear", -0.45, "global"),
    },
}
#: rest-sigma scale name -> factor on the case's 0.1 ft and 1 deg
SCALES = {"sigma1": 1.0, "sigma3": 3.0, "sigma10": 10.0}


def with_nuisances(text: str, name: str, head: str) -> str:
    """The case text with add_nuisances.py's nuisance bounds and priors, renamed."""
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


def member_text(spec: dict, test: str, name: str, config: tuple, scale: float) -> str:
    heading, f1, o1, f2, o2, frame = config
    t = dict(spec["tests"][test])
    t.update(heading_2_deg=heading, contact_1={"face": f1, "offset_m": o1}, contact_2={"face": f2, "offset_m": o2},
             geometry_notes=[
                 f"ALTERNATIVE {name} of {test.lower()}-alternatives.toml (make_alternatives.py): vehicle 2 heading "
                 f"{heading:+.0f} deg, vehicle 1's {f1} ({o1:+.2f} m) into vehicle 2's {f2} ({o2:+.2f} m; offsets to "
                 "the left on front and rear faces, forwards on the sides), the normal the inward normal of "
                 f"vehicle 2's {f2} face; dx, dy read in the {frame} frame; rest sigmas x {scale:g}."])
    d = dict(spec.get("defaults", {}), displacement_frame=frame)
    d["rest_sigma_xy_m"] = round(d["rest_sigma_xy_m"] * scale, 6)
    d["rest_sigma_yaw_deg"] = d["rest_sigma_yaw_deg"] * scale
    if scale != 1.0:
        d["rest_note"] = (f"rest positions: sigma {scale:g} x the table's last digit, {d['rest_sigma_xy_m']:g} m in x "
                          f"and y and {d['rest_sigma_yaw_deg']:g} deg in yaw (a discrete alternative of the survey's "
                          "unstated accuracy, make_alternatives.py)")
    sp = dict(spec, tests=dict(spec["tests"], **{test: t}), defaults=d)
    with tempfile.TemporaryDirectory() as tmp:
        spec_path = Path(tmp) / "vehicles.toml"
        spec_path.write_text(tomli_w.dumps(sp), encoding="utf-8")
        return import_test(HERE / "ricsac-subset.csv", test, spec_path, None)


def main(out_dir: Path = HERE) -> None:
    spec = tomllib.loads((HERE / "vehicles.toml").read_text(encoding="utf-8"))
    (out_dir / SUB).mkdir(exist_ok=True)
    for test, configs in CONFIGURATIONS.items():
        stem = test.lower()
        n = len(configs) * len(SCALES)
        entries = []
        for k, (cname, config) in enumerate(configs.items()):
            for j, (sname, scale) in enumerate(SCALES.items()):
                if k == 0 and j == 0:
                    continue                   # the case's own reading: ricsac-N-nuisance.toml
                name = f"{cname}-{sname}"
                head = (f"# ALTERNATIVE {name} of {stem}-alternatives.toml, made by make_alternatives.py (its\n"
                        "# docstring says why); with the nuisances of add_nuisances.py. The import-table header\n"
                        "# below was written for a temporary copy of the specification with this reading.\n")
                out = out_dir / SUB / f"{stem}-{name}.toml"
                out.write_text(with_nuisances(member_text(spec, test, name, config, scale), f"{stem}-{name}", head),
                               encoding="utf-8")
                load_case(out)
                entries.append((name, f"{SUB}/{out.name}"))
        base = (HERE / f"{stem}-nuisance.toml").read_text(encoding="utf-8")
        base = base.replace(f'name = "{stem}-nuisance"', f'name = "{stem}-alternatives"', 1)
        head = (f"# DISCRETE ALTERNATIVES of {stem}-nuisance.toml, made by make_alternatives.py (its docstring gives\n"
                f"# the readings and why): `workbench speed` profiles the choice among this case and the {n - 1}\n"
                f"# [[alternatives]] below (prior 1/{n} each; workbench/fit/alternatives.py).\n")
        alt = "".join(f'\n[[alternatives]]\nname = "{name}"\ncase = "{path}"\nprior = {1.0 / n:.10f}\n'
                      for name, path in entries)
        out = out_dir / f"{stem}-alternatives.toml"
        out.write_text(head + base.rstrip("\n") + "\n" + alt, encoding="utf-8")
        case = load_case(out)
        assert abs(case.own_prior - 1.0 / n) < 1e-8
        print(f"wrote {out} and {len(entries)} alternatives in {out_dir / SUB}")


if __name__ == "__main__":
    main()
