"""Fidelity: the named set of knobs that trade accuracy for run time.

``quick``, ``standard`` and ``fine`` are defined in ``protocols/fidelity-<name>.yaml``, not
here; so is ``standard-sector`` (the standard rung in a 1/5 sector of the cell), and any
``protocols/fidelity-<name>.yaml`` is found by its name; a path to any such file works too.
Knobs (units in the keys):

* ``cell``: ``standard``, ``quick`` or a mapping of ``RingShearCell`` fields in mm (and
  ``sector_fraction``, e.g. ``1/5``: a sector periodic in the angle);
* ``stiffness_scale``: k1, k2 and k_adh are all multiplied by it. The pull-off force of a
  MEPA contact after a preload F, ``f_min = k_adh F (k2 - k1) / (k1 (k2 + k_adh))``
  (REFERENCES §1 closed forms), depends only on the ratios k_adh/k1 and k2/k1, so a uniform
  scaling keeps the pull-off force per contact for the same load; only overlaps grow, as
  ``scale^(-1/n)`` (the rule of Thakur, Ooi & Ahmadian 2016 for stiffness-scaled adhesive
  models: keep the force scale, not the stiffness). A card's plastic limit φf (an overlap)
  becomes ``φf scale^(-1/n)`` for the same reason (``Material.with_stiffness_scale``).
  Whether the yield locus survives it is measured by ``shearlab study``, not assumed;
* ``shear_velocity_mm_s``: the bottom ring's speed at r_m; the run reports the inertial
  number it gives;
* ``dt_safety``: the time step as a fraction of the stable limit;
* ``servo_speed_mm_s``: the lid servo's largest speed;
* ``sample_displacement_mm``: the resolution of the shear records;
* ``steady_tolerance``: the preshear steady-state tolerance (relative change of τ between
  consecutive windows);
* ``threads``: engine threads per run (default: all);
* ``replicas``: how many fillings (seeds) ``shearlab study`` runs at this fidelity to
  measure the spread of its outputs (default 2; ``--replicas`` overrides).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from shearlab.cell import RingShearCell
from shearlab.errors import InputError
from shearlab.yamlio import read_yaml

PROTOCOL_DIR = Path(__file__).resolve().parents[1] / "protocols"
NAMED = ("quick", "standard", "fine")


@dataclass(frozen=True)
class Fidelity:
    name: str
    cell: RingShearCell
    stiffness_scale: float = 1.0
    shear_velocity_mm_s: float = 10.0
    dt_safety: float = 0.5
    servo_speed_mm_s: float = 20.0
    sample_displacement_mm: float = 0.1
    steady_tolerance: float = 0.02
    threads: int | None = None
    replicas: int = 2
    source: str = "<fidelity>"

    def to_dict(self) -> dict:
        data = asdict(self)
        data["cell"] = self.cell.describe()
        return data

    @classmethod
    def load(cls, name_or_path: str | Path) -> "Fidelity":
        """A named fidelity (``protocols/fidelity-<name>.yaml``) or a fidelity file."""
        path = Path(name_or_path)
        shipped = PROTOCOL_DIR / f"fidelity-{name_or_path}.yaml"
        if str(name_or_path) in NAMED or (not path.exists() and shipped.exists()):
            path = shipped
        if not path.exists():
            names = sorted(f.stem.removeprefix("fidelity-") for f in PROTOCOL_DIR.glob("fidelity-*.yaml"))
            raise InputError(f"{path}: fidelity file not found: allowed one of {', '.join(names)} "
                             f"or the path of a fidelity YAML file")
        data = read_yaml(path)
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_dict(cls, data: dict, source: str = "<fidelity>") -> "Fidelity":
        if not isinstance(data, dict):
            raise InputError(f"{source}: a mapping of fidelity knobs expected")
        spec = {
            "stiffness_scale": (1e-6, 10.0), "shear_velocity_mm_s": (1e-3, 5000.0),
            "dt_safety": (1e-3, 1.0), "servo_speed_mm_s": (1e-3, 5000.0),
            "sample_displacement_mm": (1e-4, 10.0), "steady_tolerance": (1e-5, 0.5),
            "threads": (1, 256), "replicas": (1, 100),
        }
        values = {}
        for key, value in data.items():
            if key in ("name", "description"):
                continue
            if key == "cell":
                values["cell"] = RingShearCell.from_dict(value, source=source)
                continue
            if key not in spec:
                raise InputError(f"{source}: {key}: unknown key; allowed "
                                 f"{sorted(list(spec) + ['cell', 'name', 'description'])}")
            low, high = spec[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (low <= value <= high):
                raise InputError(f"{source}: {key} = {value!r}: allowed a number in [{low}, {high}]")
            values[key] = int(value) if key in ("threads", "replicas") else float(value)
        values.setdefault("cell", RingShearCell.standard())
        return cls(name=str(data.get("name", Path(source).stem)), source=source, **values)
