"""The [vehicles.crush] tables of a case (crash3's crush profiles, docs/impact-crash3.md): their
keys and values, checked by the case loader after the impact model is known."""

from __future__ import annotations

from .schema import Walker, join, near, number_problem

#: [vehicles.crush] keys -> required
CRUSH_KEYS = {"width": True, "depths": True, "stiffness_a": True, "stiffness_b": True, "stiffness_g": False}


def check_crush_tables(w: Walker, vehicles: list[dict], model) -> None:
    """Each vehicle's crush table: present where the impact ``model`` (None: not known) requires one,
    its keys known, its values valid and possible on the car (:func:`crush_problems`)."""
    name = getattr(model, "name", None)
    for i, v in enumerate(vehicles):
        where, crush = f"vehicles[{i}].crush", v["crush"]
        if crush is None:
            if model is not None and "crush" in model.requires:
                w.add(where, f"missing table: impact model {name!r} needs each vehicle's crush profile "
                      "(width, depths, stiffness_a, stiffness_b)")
            continue
        if not w.clean(where):   # refused already (not a table): its keys are not asked for again
            continue
        for key in crush:
            if key == "class":  # asked for by issue 13; no citable class values were found (docs/impact-crash3.md)
                w.add(join(where, key), "stiffness classes are not provided: no published class values of A and "
                      "B could be found and cited (docs/impact-crash3.md); give stiffness_a and stiffness_b")
            elif key not in CRUSH_KEYS:
                w.add(join(where, key), "unknown key" + near(key, CRUSH_KEYS, "key"))
        for key, required in CRUSH_KEYS.items():
            value = crush.get(key)
            if value is None:
                if required:
                    w.add(join(where, key), f"missing required key {key!r}")
            elif key == "depths":
                if not isinstance(value, list) or len(value) not in (2, 4, 6):
                    w.add(join(where, key), "must be a list of 2, 4 or 6 crush depths (m), equally spaced "
                          "over the width")
                elif any(number_problem(c) or c < 0 for c in value):
                    w.add(join(where, key), f"crush depths must be non-negative numbers (m), not {value!r}")
            elif number_problem(value) or value < 0 or (value == 0 and key in ("width", "stiffness_b")):
                w.add(join(where, key), f"must be a {'positive' if key in ('width', 'stiffness_b') else 'non-negative'}"
                      f" number, not {value!r}")
        length = v.get("length")   # a crush is measured on the car
        if w.clean(f"vehicles[{i}].length") and not number_problem(length) and length > 0:
            for key, msg in crush_problems(crush, length):
                if w.clean(join(where, key)):
                    w.add(join(where, key), msg)


def crush_problems(crush: dict, length: float) -> list[tuple[str, str]]:
    """(key, message) of a crush profile that cannot be on a car ``length`` m long: a depth not less
    than the length (no car crushes through itself), a width over it (the car's longest side)."""
    out = []
    depths, width = crush.get("depths"), crush.get("width")
    if isinstance(depths, list) and depths and all(isinstance(c, (int, float)) for c in depths) \
            and max(depths) >= length:
        out.append(("depths", f"a crush depth of {max(depths):g} m is not less than the car's length {length:g} m: "
                              "no car crushes through itself (depths are in metres)"))
    if isinstance(width, (int, float)) and width > length:
        out.append(("width", f"the crush width {width:g} m is more than the car's length {length:g} m, its "
                             "longest side (the width is in metres)"))
    return out
