"""The Schulze ring shear cell as a DEM model: geometry, filling, stresses from lid force and torque.

Geometry (``RingShearCell``): an annular trough between an inner and an outer cylinder, a
flat base and a flat lid, both carrying radial bars (rows of glued spheres, kinematic
particles of the engine) or a glued monolayer of spheres as roughness. As in the Schulze
RST-01, the bottom ring (base and both cylinders) rotates and the lid is held against
rotation: its torque gives the shear stress, its vertical force the normal stress

    σ = F_z / A,   τ = T / (A r_m),   A = π (Ro² - Ri²),   r_m = (2/3)(Ro³ - Ri³)/(Ro² - Ri²)

(``../shared/DESIGN.md``; uniform τ over the annulus). The lid is servo-controlled along z
to hold the normal stress.

A sector (``sector_fraction`` f < 1, 1/f a whole number) simulates the part of the ring
between the angles 0 and 2π f, periodic in the angle (the engine's ``Scene(sector=…)``): f of
the particles and of the bars, and A above is the sector's area f π (Ro² - Ri²), so that σ
and τ are the sector's force and torque over it, with the same r_m. That the sector stands
for the whole ring is a modelling assumption (no structure longer than the sector along the
circle); ``shearlab study`` with a sector rung below the whole cell measures it
(``reports/study/copper-ore-8mc-pl-0.001-sector``).

Choices not fixed by the seed or ASTM D6773 (each a field with a default, named here):

* bars: 20 on the lid and 20 on the base, one mean particle diameter high, made of spheres of
  the mean particle radius one radius apart (half a diameter) along the radius (the seed
  does not describe its cell's bars; Schulze's cells have radial bars on lid and base);
* the cylinders' friction is the card's ``wall_friction`` (Table 1: 0), the base and lid
  friction its ``base_friction`` (0.7), for the bar spheres too (a contact with a glued
  sphere takes its wall's law; tests/engine/test_walls.py);
* the bulk density ``rho_b_kg_m3`` is the free particles' mass over ``A h``, h the lid's
  face above the base, with the bars' volume inside (as a tester's cell volume below the
  lid; not subtracted);
* filling: random insertion at solid fraction 0.33 into a taller annulus, then settling
  under gravity with the lid lifted (``protocol.Fill``: until the bed is at rest; the card's
  adhesion fraction during filling applies), then the lid is lowered onto the bed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from shearlab.engine import Scene, Servo, cylinder, plane
from shearlab.engine.scene import LEDGER_COLUMNS
from shearlab.engine.insertion import insert_spheres
from shearlab.errors import InputError
from shearlab.material import Material
from shearlab.portable import sphere_volume

def _fraction(value, where: str) -> float:
    """A fraction from a file: a number or a ratio written ``1/8``."""
    if isinstance(value, str) and "/" in value:
        top, _, bottom = value.partition("/")
        try:
            return float(top) / float(bottom)
        except (ValueError, ZeroDivisionError):
            pass
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    raise InputError(f"{where} = {value!r}: allowed a number or a ratio such as 1/8")


# wall order in every cell scene (the kinematic groups refer to these indices)
BASE, INNER, OUTER, LID = 0, 1, 2, 3
WALL_NAMES = ("base", "inner", "outer", "lid")


@dataclass(frozen=True)
class RingShearCell:
    """Dimensions of an annular shear cell (SI). ``standard()`` and ``quick()`` are presets."""

    inner_radius_m: float = 0.05
    outer_radius_m: float = 0.10
    fill_height_m: float = 0.04
    bar_count: int = 20
    bar_height_m: float | None = None  # None: one mean particle diameter
    roughness: str = "bars"  # "bars" or "particles" (a glued monolayer)
    solid_fraction: float = 0.58  # to size the particle count from the fill height
    sector_fraction: float = 1.0  # the part of the ring simulated (periodic in the angle)
    name: str = "standard"

    def __post_init__(self) -> None:
        where = f"cell {self.name!r}"
        if not (0.0 < self.inner_radius_m < self.outer_radius_m):
            raise InputError(f"{where}: inner_radius_m = {self.inner_radius_m!r}, outer_radius_m = "
                             f"{self.outer_radius_m!r}: allowed 0 < inner < outer")
        if not self.fill_height_m > 0.0:
            raise InputError(f"{where}: fill_height_m = {self.fill_height_m!r}: allowed > 0")
        if self.roughness not in ("bars", "particles"):
            raise InputError(f"{where}: roughness = {self.roughness!r}: allowed 'bars' or 'particles'")
        if self.roughness == "bars" and not (1 <= self.bar_count <= 360):
            raise InputError(f"{where}: bar_count = {self.bar_count!r}: allowed 1 … 360")
        if not (0.3 <= self.solid_fraction <= 0.7):
            raise InputError(f"{where}: solid_fraction = {self.solid_fraction!r}: allowed 0.3 … 0.7")
        f = self.sector_fraction
        copies = 1.0 / f if isinstance(f, (int, float)) and f > 0 else 0.0
        if not (0.0 < f <= 1.0 and (f == 1.0 or (copies >= 2.0 and abs(copies - round(copies)) < 1e-9))):
            raise InputError(f"{where}: sector_fraction = {f!r}: allowed 1 (the whole ring) or 1/k for a "
                             f"whole number k >= 2 (1/2, 1/4, 1/5, ...)")
        if self.roughness == "bars" and f < 1.0 and abs(self.bar_count * f - round(self.bar_count * f)) > 1e-9:
            raise InputError(f"{where}: sector_fraction = {f!r} with bar_count = {self.bar_count}: allowed a "
                             f"fraction that holds a whole number of bars (bar_count x sector_fraction "
                             f"= {self.bar_count * f:g}); e.g. {self._bar_fractions()}")

    def _bar_fractions(self) -> str:
        ks = [k for k in range(2, self.bar_count + 1) if self.bar_count % k == 0]
        return ", ".join(f"1/{k}" for k in ks[:6]) or "1"

    @property
    def sector_angle(self) -> float:
        """The simulated sector's angle (rad): 2π × ``sector_fraction``."""
        return 2.0 * math.pi * self.sector_fraction

    @classmethod
    def standard(cls) -> "RingShearCell":
        """Ri 50 mm, Ro 100 mm, 40 mm fill (the large Schulze cell; DESIGN.md)."""
        return cls()

    @classmethod
    def quick(cls) -> "RingShearCell":
        """Ri 30 mm, Ro 60 mm, 24 mm fill: about 900 copper-ore spheres, for fast runs."""
        return cls(inner_radius_m=0.03, outer_radius_m=0.06, fill_height_m=0.024, bar_count=12,
                   name="quick")

    @classmethod
    def from_dict(cls, data: dict, source: str = "cell") -> "RingShearCell":
        """From a protocol or fidelity file's ``cell:`` section (mm at the edge)."""
        if isinstance(data, str):
            presets = {"standard": cls.standard, "quick": cls.quick}
            if data not in presets:
                raise InputError(f"{source}: cell = {data!r}: allowed {sorted(presets)} or a mapping")
            return presets[data]()
        data = dict(data)
        base = cls.quick() if data.pop("preset", "standard") == "quick" else cls.standard()
        keys = {"inner_radius_mm": "inner_radius_m", "outer_radius_mm": "outer_radius_m",
                "fill_height_mm": "fill_height_m", "bar_height_mm": "bar_height_m"}
        changes = {}
        for key, value in data.items():
            if key in keys:
                changes[keys[key]] = float(value) / 1000.0
            elif key in ("bar_count", "roughness", "solid_fraction", "name"):
                changes[key] = value
            elif key == "sector_fraction":
                changes[key] = _fraction(value, f"{source}: cell.sector_fraction")
            else:
                allowed = sorted(list(keys) + ["bar_count", "roughness", "solid_fraction", "sector_fraction",
                                               "name", "preset"])
                raise InputError(f"{source}: cell.{key}: unknown key; allowed {allowed}")
        return replace(base, **changes)

    # ---- geometry -------------------------------------------------------------------------
    @property
    def area_m2(self) -> float:
        """Area of the simulated annulus ``A = f π (Ro² - Ri²)`` (f = ``sector_fraction``)."""
        return self.sector_fraction * math.pi * (self.outer_radius_m**2 - self.inner_radius_m**2)

    @property
    def shear_radius_m(self) -> float:
        """Torque radius ``r_m = (2/3)(Ro³ - Ri³)/(Ro² - Ri²)`` (uniform τ over the annulus)."""
        ro, ri = self.outer_radius_m, self.inner_radius_m
        return 2.0 / 3.0 * (ro**3 - ri**3) / (ro**2 - ri**2)

    def stresses(self, lid_force_z_n, lid_torque_nm):
        """``(σ, τ)`` in Pa from the lid's vertical force and torque."""
        return (np.asarray(lid_force_z_n) / self.area_m2,
                np.asarray(lid_torque_nm) / (self.area_m2 * self.shear_radius_m))

    MIN_FILL_DIAMETERS = 2.0  # below this the lid's bars meet the base's through a monolayer
    MIN_WIDTH_DIAMETERS = 2.0

    def check_fits(self, material: Material) -> None:
        """Refuse (before anything is built) a cell too shallow or too narrow for the particles:
        a nearly empty cell has no bed for a shear zone; the message names the field."""
        d = 2.0 * material.size_distribution.mean_radius()
        if self.fill_height_m < self.MIN_FILL_DIAMETERS * d:
            raise InputError(f"cell {self.name!r}: fill_height_mm = {1e3 * self.fill_height_m:g}: allowed >= "
                             f"{1e3 * self.MIN_FILL_DIAMETERS * d:g} ({self.MIN_FILL_DIAMETERS:g} mean particle "
                             f"diameters of {material.name}; a nearly empty cell has no bed to shear)")
        width = self.outer_radius_m - self.inner_radius_m
        if width < self.MIN_WIDTH_DIAMETERS * d:
            raise InputError(f"cell {self.name!r}: outer_radius_mm - inner_radius_mm = {1e3 * width:g}: allowed >= "
                             f"{1e3 * self.MIN_WIDTH_DIAMETERS * d:g} ({self.MIN_WIDTH_DIAMETERS:g} mean particle diameters)")

    def particle_count(self, material: Material) -> int:
        """Spheres that fill the cell (its sector) to ``fill_height_m`` at ``solid_fraction``."""
        return int(round(self.sector_fraction * material.particle_count(
            self.inner_radius_m, self.outer_radius_m, self.fill_height_m, self.solid_fraction)))

    def bar_height(self, material: Material) -> float:
        return self.bar_height_m if self.bar_height_m is not None else 2.0 * material.size_distribution.mean_radius()

    def describe(self) -> dict:
        """Dimensions in mm for run.json and reports. ``sector_fraction`` only for a sector:
        a whole ring's description (and so the identity of its runs and checkpoints) is what
        it was before sectors existed."""
        described = {"name": self.name, "inner_radius_mm": 1e3 * self.inner_radius_m,
                     "outer_radius_mm": 1e3 * self.outer_radius_m, "fill_height_mm": 1e3 * self.fill_height_m,
                     "area_mm2": 1e6 * self.area_m2, "shear_radius_mm": 1e3 * self.shear_radius_m,
                     "roughness": self.roughness, "bar_count": self.bar_count}
        if self.sector_fraction < 1.0:
            described["sector_fraction"] = self.sector_fraction
        return described

    # ---- roughness ------------------------------------------------------------------------
    def roughness_spheres(self, material: Material, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``(centres, radius)`` of one face's roughness, on a face at z = 0 facing +z."""
        r_bar = material.size_distribution.mean_radius()
        height = self.bar_height(material)
        if self.roughness == "particles":
            radii = np.full(int(0.5 * self.area_m2 / (math.pi * r_bar**2)), r_bar)
            pos = insert_spheres(radii, "annulus", (self.inner_radius_m, self.outer_radius_m, 0.0, 2 * r_bar,
                                                    self.sector_angle), seed=int(rng.integers(2**31)))
            return pos, r_bar
        layers = max(1, int(round((height - r_bar) / r_bar)))
        radial = np.arange(self.inner_radius_m + r_bar, self.outer_radius_m - r_bar + 1e-12, r_bar)
        angles = 2.0 * math.pi * np.arange(self.bar_count) / self.bar_count
        if self.sector_fraction < 1.0:  # the sector's bars, half a bar pitch off the seams
            angles = angles[: int(round(self.bar_count * self.sector_fraction))] + math.pi / self.bar_count
        z = r_bar + r_bar * np.arange(layers) * (height - 2 * r_bar) / max(1, layers - 1) / r_bar \
            if layers > 1 else np.array([height - r_bar])
        z = np.atleast_1d(z)
        points = [(rho * math.cos(a), rho * math.sin(a), zz) for a in angles for rho in radial for zz in z]
        return np.array(points), r_bar


@dataclass
class CellModel:
    """A filled ring shear cell: the engine scene plus what the measurements need."""

    cell: RingShearCell
    material: Material
    scene: Scene
    n_free: int
    free_mass_kg: float
    bar_height_m: float
    seed: int
    fill_report: dict = field(default_factory=dict)

    # ---- controls ------------------------------------------------------------------------
    def set_normal_stress(self, sigma_pa: float, max_speed_m_s: float, integral_time_s: float = 0.01,
                          filter_time_s: float = 5e-4) -> None:
        """Servo the lid to hold ``σ`` (Pa): a PI servo on the lid force low-pass filtered over
        0.5 ms, at full speed ``max_speed_m_s`` for a 20 % force error, with an integral
        time of 10 ms that removes the steady error while the bed dilates or compacts."""
        target = sigma_pa * self.cell.area_m2
        gain = max_speed_m_s / max(target, 1e-9) / 0.2
        self.scene.set_wall_motion("lid", servo=Servo(target, gain, max_speed_m_s, integral_time_s,
                                                      filter_time_s))

    def set_shear_velocity(self, velocity_m_s: float) -> None:
        """Rotate the bottom ring (base and cylinders) at ``velocity`` along the circle ``r_m``."""
        omega = velocity_m_s / self.cell.shear_radius_m
        for name in ("base", "inner", "outer"):
            self.scene.set_wall_motion(name, omega=omega)

    def mean_height_m(self) -> float:
        """Mean height of the free particles' centres."""
        free = self.scene.kin_group < 0
        return float(self.scene.pos[free, 2].mean()) if free.any() else 0.0

    def lid_height_m(self) -> float:
        """Height of the lid's face above the base (what ``lid_height_mm`` records)."""
        return float(self.scene.wall_origin[self.scene.wall_index("lid"), 2])

    def lower_lid_onto_bed(self, gap_m: float = 1e-3) -> None:
        """Move the lid (with its bars) down to ``gap`` above the highest free particle."""
        free = self.scene.kin_group < 0
        top = float((self.scene.pos[free, 2] + self.scene.radius[free]).max())
        self.scene.move_wall("lid", (0.0, 0.0, top + self.bar_height_m + gap_m))

    # ---- measurements --------------------------------------------------------------------
    def records(self, samples: pd.DataFrame, stage: str) -> pd.DataFrame:
        """Stage records in the units at the edge: kPa, mm, kg/m³."""
        sigma, tau = self.cell.stresses(samples["lid_fz_n"], samples["lid_torque_nm"])
        height = samples["lid_z_m"].to_numpy()
        volume = self.cell.area_m2 * height
        return pd.DataFrame({
            "stage": stage,
            "step": samples["step"].to_numpy(),
            "time_s": samples["time_s"].to_numpy(),
            "sigma_kpa": sigma / 1e3,
            "tau_kpa": tau / 1e3,
            "lid_height_mm": 1e3 * height,
            "rho_b_kg_m3": self.free_mass_kg / volume,
            "shear_displacement_mm": 1e3 * samples["base_angle_rad"].to_numpy() * self.cell.shear_radius_m,
            "kinetic_energy_j": samples["kinetic_energy_j"].to_numpy(),
            "max_overlap_ratio": samples["max_overlap_ratio"].to_numpy(),
            "contacts": samples["contacts"].to_numpy(),
            **{col: samples[col].to_numpy() for col in LEDGER_COLUMNS if col in samples},
        })


def build_cell(cell: RingShearCell, material: Material, *, seed: int = 1, dt_safety: float = 0.5,
               max_stress_pa: float = 1e5, max_speed_m_s: float = 0.5, threads: int | None = None,
               insertion_fraction: float = 0.33, ledger: bool = False) -> CellModel:
    """Insert the particles and bars, build the scene (lid lifted, not yet settled).

    ``max_stress_pa`` and ``max_speed_m_s`` are the largest normal stress and wall speed the
    test will apply: the time step is computed for them. ``ledger`` compiles the engine's
    energy ledger into the scene (verification runs; the records gain its columns).
    """
    cell.check_fits(material)
    rng = np.random.default_rng(seed)
    n = cell.particle_count(material)
    radii = material.sample_radii(n, rng)
    bar_height = cell.bar_height(material)
    particle_volume = float(np.sum(sphere_volume(radii)))
    # random sequential insertion jams near 0.38 of the volume its centres can reach; in a
    # shallow or narrow cell the walls take a large part of it, so size the region on the
    # centres' annulus and add the two end layers
    r_max = float(radii.max())
    centre_area = cell.sector_fraction * math.pi * ((cell.outer_radius_m - r_max) ** 2
                                                    - (cell.inner_radius_m + r_max) ** 2)
    if centre_area <= 0.0:
        raise InputError(f"cell: outer_radius_mm - inner_radius_mm = {1e3 * (cell.outer_radius_m - cell.inner_radius_m):g}: "
                         f"allowed more than the largest particle diameter ({2e3 * r_max:g} mm)")
    height = particle_volume / (insertion_fraction * centre_area)
    z0 = bar_height
    z1 = z0 + 1.15 * height + 2.0 * r_max
    pos = insert_spheres(radii, "annulus", (cell.inner_radius_m, cell.outer_radius_m, z0, z1, cell.sector_angle),
                         seed=int(rng.integers(2**31)))
    lid_z = z1 + bar_height + 2e-3
    base_pts, r_bar = cell.roughness_spheres(material, rng)
    lid_pts = base_pts.copy()
    lid_pts[:, 2] = lid_z - lid_pts[:, 2]
    all_pos = np.vstack([pos, base_pts, lid_pts])
    all_r = np.concatenate([radii, np.full(len(base_pts) + len(lid_pts), r_bar)])
    kinematic = np.concatenate([np.full(n, -1), np.full(len(base_pts), BASE), np.full(len(lid_pts), LID)])
    base_law = material.wall_law("base")
    wall_law = material.wall_law("wall")
    walls = [
        plane((0, 0, 0), (0, 0, 1), law=base_law, axis=(0, 0, 1), name="base"),
        cylinder((0, 0, 0), (0, 0, 1), cell.inner_radius_m, inside=False, law=wall_law, name="inner"),
        cylinder((0, 0, 0), (0, 0, 1), cell.outer_radius_m, inside=True, law=wall_law, name="outer"),
        plane((0, 0, lid_z), (0, 0, -1), law=base_law, axis=(0, 0, 1), name="lid"),
    ]
    scene = Scene(all_r, all_pos, density=material.density, law=material.contact_law(), walls=walls,
                  kinematic=kinematic, dt_safety=dt_safety, max_stress=max_stress_pa,
                  sector=cell.sector_angle if cell.sector_fraction < 1.0 else None,
                  impact_speed=max(max_speed_m_s, math.sqrt(2 * 9.81 * z1)), threads=threads,
                  ledger=ledger)
    scene.set_law(material.filling_contact_law())
    free_mass = float(np.sum(sphere_volume(radii)) * material.density)
    return CellModel(cell, material, scene, n, free_mass, bar_height, seed)
