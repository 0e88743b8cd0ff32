"""The named hand-over between the strategy's chain and its leaf, against `VALUE_FIELDS`."""
from vehcan.estimators.values import (FRICTION_FIELDS, VALUE_FIELDS, WHEELS, ChainStep, LateralInputs,
                                     complete, estimates)


def _sentinel_step():
    """A ChainStep whose every field holds its own name (per wheel: name_FL ... name_RR)."""
    fields = {}
    for name in ChainStep._fields:
        if name in ("lateral", "noise", "fy_budget"):
            continue
        per_wheel = name in ("fx", "fz", "slip", "fx_valid", "fz_valid", "slip_valid", "slip_std",
                             "fx_std", "fz_std")
        if per_wheel:
            quantity, _, suffix = name.partition("_")
            fields[name] = tuple(f"{quantity}_{w}" + (f"_{suffix}" if suffix else "") for w in WHEELS)
        elif name == "friction":
            fields[name] = FRICTION_FIELDS
        else:
            fields[name] = name
    lateral = LateralInputs(*(f"lat_{f}" for f in LateralInputs._fields))
    return ChainStep(lateral=lateral, noise=("r_ay", "r_yaw"), fy_budget="budget", **fields)


def test_complete_puts_every_named_value_at_its_value_fields_position():
    fy = tuple(f"fy_{w}" for w in WHEELS)
    fy_std = tuple(f"fy_{w}_std" for w in WHEELS)
    out = complete(_sentinel_step(), fy, "FYOK", fy_std)
    assert len(out) == len(VALUE_FIELDS)
    for name, value in zip(VALUE_FIELDS, out):
        expected = "FYOK" if name.startswith("fy_") and name.endswith("_valid") else name
        assert value == expected, name


def test_estimates_reads_every_field_by_name():
    values = tuple(float(i) for i in range(len(VALUE_FIELDS)))
    e = estimates(values)
    for i, name in enumerate(VALUE_FIELDS):
        parts = name.split("_")
        if len(parts) >= 2 and parts[1] in WHEELS:
            array = parts[0] + ("_" + "_".join(parts[2:]) if len(parts) > 2 else "")
            got = getattr(e, array)[WHEELS.index(parts[1])]
            assert got == (bool(i) if array.endswith("_valid") else float(i)), name
        else:
            got = getattr(e, name)
            assert got == values[i], name
