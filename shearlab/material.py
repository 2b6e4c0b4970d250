"""Material cards: the schema, validation with one-line errors, and the derived values.

A card is a YAML file (``materials/*.yaml``) that describes one bulk solid as DEM spheres:
size distribution, density, elastic constants, the particle-particle contact law, the
particle-wall friction, and optional reference laboratory results. :class:`Material` is
the validated, frozen form of a card; the ring-shear code takes everything it needs from it
(:meth:`Material.contact_law`, :meth:`Material.wall_law`, :meth:`Material.sample_radii`).

Units
-----
Every value on the card carries its unit in the key name (``radius_mean_mm``,
``density_kg_m3``, ``youngs_modulus_gpa``, ``k1_n_per_m_pow_n``, ``consolidation_stress_kpa``,
``..._deg``); keys without a unit suffix are dimensionless (``poisson_ratio``,
``restitution``, friction coefficients, ``..._fraction``). Inside :class:`Material` all
values are SI (m, kg/m^3, Pa, N/m^n, s) unless the attribute name says otherwise
(``..._deg``, ``..._percent``). ``N/m^n`` is the unit of a MEPA coefficient ``k`` in
``f = k δ^n``: for the seed's n = 3/2 that is N/m^1.5, although the seed's Table 1 writes N/m.

Card layout (every key, unit, default and range: :data:`SCHEMA`, or ``schema_rows()``)::

    name, description, source
    particles:            density_kg_m3, youngs_modulus_gpa, poisson_ratio,
      size_distribution:  kind: truncated_gaussian  (radius_mean_mm, radius_spread_fraction,
                                                     radius_std_fraction, radius_min_mm,
                                                     radius_max_mm)
                          kind: table               (radius_mm, number_fraction | mass_fraction)
    contact:              law (mepa | hertz | linear), restitution, static_friction,
                          rolling_friction, rolling_damping, friction_load,
                          mepa: n, k1_n_per_m_pow_n, k2_n_per_m_pow_n, k_adh_n_per_m_pow_n,
                                kappa_t, filling_adhesion_fraction, plastic_limit_fraction
                          linear: kn_n_per_m, kt_n_per_m, kappa_t
    walls:                wall_friction, base_friction, rolling_friction, adhesion_fraction,
                          (hertz only) youngs_modulus_gpa, poisson_ratio
    reference:            source, moisture_content_percent, consolidation_stress_kpa,
                          jenike_internal_friction_deg, dem_internal_friction_deg,
                          simulation_time_step_s

Choices (the seed, del Cid & Mustoe, leaves these open; each is a default a card can change)
-------------------------------------------------------------------------------------------
* **Derived k2.** The seed says k2 "is derived from the material properties such as Young's
  modulus, Poisson's ratio and particle density" without the formula; how Table 1's
  k2 = 2.37e9 was obtained is unknown. Table 1's value is 0.66 × the Hertz coefficient
  ``4/3 E* sqrt(R*)`` of two mean spheres (E = 119 GPa, ν = 0.34, R = 3.175 mm). When a MEPA
  card omits k2 we use exactly that Hertz coefficient, ``k2 = 4/3 E* sqrt(R*)`` with
  ``E* = E / (2 (1 - ν²))`` and ``R* = r_mean / 2`` (r_mean the mean radius of the
  distribution); it has the units N/m^1.5, so it is allowed only for n = 3/2. The density
  does not enter. ``shearlab validate --explain`` prints the ratio of k2 to this coefficient.
* **Derived k1.** When omitted, ``k1 = k2 / 5`` (the seed: "k1 is equivalent to 1/5 k2").
* **Restitution** (required key): Table 1 gives no damping. The shipped cards use e = 0.5 and
  say so; MEPA's hysteresis dissipates on top of it (``../shared/REFERENCES.md`` §1.7).
* **Adhesion while filling.** The seed sets k_adh "to a percentage of unloading/reloading
  stiffness value in the filling process" and does not give the percentage. Table 1's k_adh
  values are 15.0 % (5 % mc) and 25.0 % (8 % mc) of k2, so the sentence may describe k_adh
  itself. ``filling_adhesion_fraction`` (default 1.0, the full k_adh) scales k_adh during
  filling (:meth:`Material.filling_contact_law`).
* **Walls.** Table 1's "wall friction" (0.0) is the particle-wall μs of the inner and outer
  cylinders; its "base friction" (0.7) is the μs of the base *and* the lid (both carry the
  bars that shear the sample). The particle-wall law is the particle-particle law with that
  μs, the card's wall rolling friction (default: the particle μr) and the card's wall adhesion
  (default ``adhesion_fraction = 0``: no adhesion to walls; the seed says nothing about it).
* **Rolling damping** η_r of the Ai et al. (2011) type C dashpot: not in the seed; default 0
  (dashpot off, as in :class:`shearlab.engine.ContactLaw`).
* **Friction load** ``friction_load`` (default ``elastic``): the load N that caps sliding
  and rolling. ``elastic`` is Luding's ``N = max(0, f_hys + k_adh δ^n)``
  (``../shared/REFERENCES.md`` §1.5); ``hysteretic`` is the seed's eq. (6),
  ``f_t <= μs f_hys``; ``total`` is ``|fn|`` (LIGGGHTS, Yade). Walls take the card's choice.
* **Plastic limit** ``plastic_limit_fraction`` φf (default 0: none, the seed's law): MEPA's
  plastic overlap grows with every new maximum of a contact's overlap, and with it the
  pull-off force the contact holds. Luding (2008) caps it, ``δp <= φf 2R*`` (his φf, Yade's
  ``LudingPhys.DeltPNull``); past the cap the contact is elastic on its k2 line
  (``shearlab/engine/laws.py``, ``plastic_overlap``). Not in the seed; offered because the
  moist ore's presheared beds harden while their contacts' δmax grows (README).
* **Tangential stiffness** ``k_t = κ n k1 δmax^(n-1)`` with ``kappa_t`` (κ, default 1) —
  κ = 1 is the seed's "k_t = k1" at n = 1 (``shearlab/engine/laws.py``, choice 6).
* **Size distribution.** "±10 %" of the mean radius sets the truncation bounds
  ``r_mean (1 ± f)``; the seed does not give the Gaussian's standard deviation, and by default
  ``radius_std_fraction = radius_spread_fraction`` (σ = 10 % of the mean, truncated at ±1 σ,
  which gives a sample standard deviation of about 5.4 % of the mean). The seed's rounded
  bounds [2.85, 3.49] mm can be given as ``radius_min_mm``/``radius_max_mm``. Radii are drawn
  by inverting the truncated normal's distribution function, ``r = r_mean + σ Φ⁻¹(Φ(α) +
  u (Φ(β) − Φ(α)))`` with ``u`` uniform and SciPy's ``ndtr``/``ndtri`` (not
  ``scipy.stats.truncnorm.rvs``, whose NumPy logarithms and exponentials take other last
  bits on AVX-512 hosts, so that one seed filled another bed there: see
  ``shearlab/portable.py``).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.special import ndtr, ndtri
from scipy.stats import truncnorm

from shearlab.engine.laws import FRICTION_LOAD_RULES, FRICTION_LOADS, ContactLaw
from shearlab.engine.timestep import DEFAULT_DT_SAFETY, TimeStepEstimate, estimate_time_step, rayleigh_time
from shearlab.errors import InputError
from shearlab.portable import power, sphere_volume
from shearlab.yamlio import read_yaml

__all__ = [
    "DerivedValues",
    "KeySpec",
    "Material",
    "ReferenceResults",
    "SCHEMA",
    "SizeDistribution",
    "hertz_coefficient",
    "read_card",
    "schema_rows",
]

CONTACT_LAWS = ("mepa", "hertz", "linear")
SIZE_KINDS = ("truncated_gaussian", "table")
WALL_KINDS = ("wall", "base", "lid")

# Standard cell of ../shared/DESIGN.md (the large Schulze cell): defaults of the cell arguments.
STANDARD_INNER_RADIUS_M = 0.050
STANDARD_OUTER_RADIUS_M = 0.100
STANDARD_FILL_HEIGHT_M = 0.040
STANDARD_SOLID_FRACTION = 0.58
DEFAULT_LOAD_PA = 100e3  # load for the time-step estimate when the card has no consolidation stress
DEFAULT_IMPACT_SPEED_M_S = 1.0  # filling: a free fall of about 5 cm

FRACTION_SUM_TOLERANCE = 1e-3


# ---- schema ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class KeySpec:
    """One card key: where it lives, its unit, its SI attribute, default and allowed range.

    ``to_si`` multiplies the card value into SI. ``low``/``high`` bound the *card* value
    (``low_open``/``high_open``: strict). ``laws``/``kinds``: the contact laws or size
    distribution kinds the key belongs to (empty: all). ``default`` is in card units; ``None``
    with ``required=False`` means "derived" or "absent" (see ``note``).
    """

    path: str
    attribute: str
    kind: str = "number"  # number | text | choice | numbers
    unit: str = ""
    to_si: float = 1.0
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    required: bool = True
    default: Any = None
    choices: tuple = ()
    laws: tuple = ()
    kinds: tuple = ()
    note: str = ""

    @property
    def section(self) -> str:
        return self.path.rpartition(".")[0]

    @property
    def key(self) -> str:
        return self.path.rpartition(".")[2]

    def allowed(self) -> str:
        """The allowed values as text (for messages and the schema table)."""
        if self.kind == "text":
            return "a text"
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        unit = f" {self.unit}" if self.unit else ""
        what = "each value" if self.kind == "numbers" else "a number"
        if self.low is not None and self.high is not None:
            return (f"{what} with {_fmt(self.low)} {'<' if self.low_open else '<='} value "
                    f"{'<' if self.high_open else '<='} {_fmt(self.high)}{unit}")
        if self.low is not None:
            return f"{what} {'>' if self.low_open else '>='} {_fmt(self.low)}{unit}"
        return what + unit

    def in_range(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            return False
        if self.high is not None and (value > self.high or (self.high_open and value == self.high)):
            return False
        return True


_MEPA = ("mepa",)
_GAUSS = ("truncated_gaussian",)
_TABLE = ("table",)
_SIZE = "particles.size_distribution"

SCHEMA: tuple[KeySpec, ...] = (
    KeySpec("name", "name", "text", note="identifies the material in reports"),
    KeySpec("description", "description", "text", required=False, default=""),
    KeySpec("source", "source", "text", required=False, default="", note="literature source of the values"),
    # particles
    KeySpec("particles.density_kg_m3", "density", unit="kg/m^3", low=10.0, high=30000.0, low_open=True,
            note="particle (solid) density"),
    KeySpec("particles.youngs_modulus_gpa", "youngs_modulus", unit="GPa", to_si=1e9, low=1e-6, high=2000.0),
    KeySpec("particles.poisson_ratio", "poisson_ratio", low=-1.0, high=0.5, low_open=True, high_open=True),
    # size distribution (section particles.size_distribution)
    KeySpec(f"{_SIZE}.kind", "kind", "choice", choices=SIZE_KINDS),
    KeySpec(f"{_SIZE}.radius_mean_mm", "radius_mean", unit="mm", to_si=1e-3, low=0.001, high=1000.0,
            kinds=_GAUSS, note="mean of the Gaussian before truncation"),
    KeySpec(f"{_SIZE}.radius_spread_fraction", "spread_fraction", low=0.0, high=1.0, high_open=True,
            kinds=_GAUSS, note="± fraction of the mean: truncation bounds r_mean (1 ± f)"),
    KeySpec(f"{_SIZE}.radius_std_fraction", "std_fraction", low=0.0, high=1.0, required=False,
            kinds=_GAUSS, note="Gaussian σ / r_mean; default: radius_spread_fraction"),
    KeySpec(f"{_SIZE}.radius_min_mm", "radius_min", unit="mm", to_si=1e-3, low=0.001, high=1000.0,
            required=False, kinds=_GAUSS, note="lower truncation bound; default r_mean (1 - f)"),
    KeySpec(f"{_SIZE}.radius_max_mm", "radius_max", unit="mm", to_si=1e-3, low=0.001, high=1000.0,
            required=False, kinds=_GAUSS, note="upper truncation bound; default r_mean (1 + f)"),
    KeySpec(f"{_SIZE}.radius_mm", "radii", "numbers", unit="mm", to_si=1e-3, low=0.001, high=1000.0,
            kinds=_TABLE, note="the radii of a discrete distribution"),
    KeySpec(f"{_SIZE}.number_fraction", "number_fractions", "numbers", low=0.0, high=1.0, required=False,
            kinds=_TABLE, note="one per radius, sum 1; exactly one of number_fraction, mass_fraction"),
    KeySpec(f"{_SIZE}.mass_fraction", "mass_fractions", "numbers", low=0.0, high=1.0, required=False,
            kinds=_TABLE, note="one per radius, sum 1; exactly one of number_fraction, mass_fraction"),
    # contact law, particle-particle
    KeySpec("contact.law", "law", "choice", choices=CONTACT_LAWS),
    KeySpec("contact.n", "n", low=1.0, high=3.0, laws=_MEPA, note="exponent of f = k δ^n (seed: 1.5)"),
    KeySpec("contact.k1_n_per_m_pow_n", "k1", unit="N/m^n", low=0.0, low_open=True, required=False,
            laws=_MEPA, note="virgin loading; default k2 / 5"),
    KeySpec("contact.k2_n_per_m_pow_n", "k2", unit="N/m^n", low=0.0, low_open=True, required=False,
            laws=_MEPA, note="unloading/reloading; default 4/3 E* sqrt(R*) (n = 1.5 only)"),
    KeySpec("contact.k_adh_n_per_m_pow_n", "k_adh", unit="N/m^n", low=0.0, laws=_MEPA,
            note="adhesive branch; 0 = no cohesion"),
    KeySpec("contact.kn_n_per_m", "kn", unit="N/m", low=0.0, low_open=True, laws=("linear",)),
    KeySpec("contact.kt_n_per_m", "kt", unit="N/m", low=0.0, required=False, laws=("linear",),
            note="default kappa_t × kn"),
    KeySpec("contact.kappa_t", "kappa_t", low=0.0, high=10.0, required=False, default=1.0,
            laws=("mepa", "linear"), note="mepa: k_t = κ n k1 δmax^(n-1); linear: kt = κ kn"),
    KeySpec("contact.restitution", "restitution", low=0.0, high=1.0, low_open=True,
            note="viscous damping as a restitution coefficient; 1 = undamped"),
    KeySpec("contact.static_friction", "mu_s", low=0.0, high=10.0, note="particle-particle μs"),
    KeySpec("contact.rolling_friction", "mu_r", low=0.0, high=10.0, note="particle-particle μr"),
    KeySpec("contact.rolling_damping", "rolling_damping", low=0.0, high=1.0, required=False, default=0.0,
            note="η_r of the type C rolling dashpot; 0 = off"),
    KeySpec("contact.friction_load", "friction_load", "choice", choices=tuple(FRICTION_LOADS), required=False,
            default="elastic", note="the load N of the Coulomb and rolling caps: elastic = max(0, f_hys + "
            "k_adh δ^n) (Luding), hysteretic = max(0, f_hys) (the seed's eq. 6), total = |fn| (LIGGGHTS)"),
    KeySpec("contact.plastic_limit_fraction", "plastic_limit", low=0.0, high=1.0, high_open=True,
            required=False, default=0.0, laws=_MEPA,
            note="Luding's cap δp <= φf 2R* on the plastic overlap; 0 = none (the seed's law)"),
    KeySpec("contact.filling_adhesion_fraction", "filling_adhesion_fraction", low=0.0, high=1.0,
            required=False, default=1.0, laws=_MEPA, note="k_adh during filling = fraction × k_adh"),
    # walls
    KeySpec("walls.wall_friction", "wall_friction", low=0.0, high=10.0,
            note="particle-wall μs of the inner and outer cylinders"),
    KeySpec("walls.base_friction", "base_friction", low=0.0, high=10.0,
            note="particle-wall μs of the base and the lid"),
    KeySpec("walls.rolling_friction", "wall_rolling_friction", low=0.0, high=10.0, required=False,
            note="particle-wall μr; default the particle μr"),
    KeySpec("walls.adhesion_fraction", "wall_adhesion_fraction", low=0.0, high=1.0, required=False,
            default=0.0, laws=_MEPA, note="particle-wall k_adh = fraction × k_adh; 0 = none"),
    KeySpec("walls.youngs_modulus_gpa", "wall_youngs_modulus", unit="GPa", to_si=1e9, low=1e-6, high=2000.0,
            required=False, laws=("hertz",), note="default: walls of the particle material"),
    KeySpec("walls.poisson_ratio", "wall_poisson_ratio", low=-1.0, high=0.5, low_open=True, high_open=True,
            required=False, laws=("hertz",), note="default: walls of the particle material"),
    # reference results (optional section)
    KeySpec("reference.source", "source", "text", required=False, default=""),
    KeySpec("reference.moisture_content_percent", "moisture_content_percent", unit="%", low=0.0,
            high=100.0, required=False),
    KeySpec("reference.consolidation_stress_kpa", "consolidation_stress_pa", unit="kPa", to_si=1e3,
            low=0.0, high=1e5, low_open=True, required=False, note="σ_pre of the reference tests"),
    KeySpec("reference.jenike_internal_friction_deg", "jenike_internal_friction_deg", unit="deg",
            low=0.0, high=90.0, low_open=True, high_open=True, required=False),
    KeySpec("reference.dem_internal_friction_deg", "dem_internal_friction_deg", unit="deg",
            low=0.0, high=90.0, low_open=True, high_open=True, required=False,
            note="the source's own DEM result"),
    KeySpec("reference.bulk_density_min_kg_m3", "bulk_density_min", unit="kg/m^3", low=0.0, high=30000.0,
            low_open=True, required=False, note="laboratory bulk density, lowest (of its stresses)"),
    KeySpec("reference.bulk_density_max_kg_m3", "bulk_density_max", unit="kg/m^3", low=0.0, high=30000.0,
            low_open=True, required=False, note="laboratory bulk density, highest (of its stresses)"),
    KeySpec("reference.simulation_time_step_s", "simulation_time_step_s", unit="s", low=0.0,
            high=1.0, low_open=True, required=False, note="the source's DEM step; shown, never used"),
)

_SPEC_BY_PATH = {spec.path: spec for spec in SCHEMA}


def schema_rows() -> list[tuple[str, str, str, str, str]]:
    """``(key, unit, default, allowed, note)`` for every card key (documentation, ``--help``)."""
    rows = []
    for spec in SCHEMA:
        if spec.required:
            default = "required"
        elif spec.default is not None:
            default = repr(spec.default)
        else:
            default = "derived/absent"
        scope = ""
        if spec.laws:
            scope = f"law {'|'.join(spec.laws)}; "
        if spec.kinds:
            scope = f"kind {'|'.join(spec.kinds)}; "
        rows.append((spec.path, spec.unit or "-", default, spec.allowed(), scope + spec.note))
    return rows


# ---- small helpers ------------------------------------------------------------------------
def _fmt(value: Any) -> str:
    """A value as it appears in a message: numbers with up to 6 significant digits."""
    if isinstance(value, bool) or value is None:
        return repr(value)
    if isinstance(value, (int, float, np.floating, np.integer)):
        text = f"{float(value):.6g}"
        return text
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _fail(source: str, path: str, value: str, problem: str, allowed: str) -> InputError:
    """The one-line error: file, dotted field path, value, what is wrong and what is allowed."""
    message = f"{source}: {path} = {value}: {problem}; allowed {allowed}"
    return InputError(" ".join(message.split()))


def _card_number(value_si: float, spec: KeySpec) -> float:
    """SI back to the card unit, rounded to 15 digits so a card round trip is exact."""
    return float(f"{value_si / spec.to_si:.15g}")


def hertz_coefficient(youngs_modulus: float, poisson_ratio: float, r_eff: float) -> float:
    """``4/3 E* sqrt(R*)`` (N/m^1.5) for two spheres of one material: ``E* = E / (2 (1 - ν²))``."""
    e_star = youngs_modulus / (2.0 * (1.0 - poisson_ratio**2))
    return 4.0 / 3.0 * e_star * math.sqrt(r_eff)


def read_card(path: str | Path) -> Any:
    """The raw YAML of a card (nested dicts, card units), read with :func:`shearlab.yamlio.read_yaml`:
    floats such as ``4.75e8`` are numbers, duplicate keys are refused. Problems raise
    :class:`InputError` (one line)."""
    return read_yaml(path, what="a YAML material card")


# ---- the parts of a card ----------------------------------------------------------------------
def _check_number(source: str, spec: KeySpec, value_si: float | None) -> None:
    """Range check of one SI value, reported in card units."""
    if value_si is None:
        if spec.required:
            raise _fail(source, spec.path, "(missing)", "required key missing", spec.allowed())
        return
    if isinstance(value_si, bool) or not isinstance(value_si, (int, float, np.integer, np.floating)):
        raise _fail(source, spec.path, _fmt(value_si), f"wrong type ({type(value_si).__name__})", spec.allowed())
    card = _card_number(value_si, spec) if math.isfinite(value_si) else value_si
    if not spec.in_range(card):
        raise _fail(source, spec.path, _fmt(card), "out of range", spec.allowed())


@dataclass(frozen=True)
class SizeDistribution:
    """Particle radii: a truncated Gaussian or a table of radii and fractions. SI (m).

    * ``truncated_gaussian``: Gaussian of mean ``radius_mean`` and standard deviation
      ``std_fraction × radius_mean`` truncated to ``[radius_min, radius_max]`` (defaults
      ``radius_mean (1 ∓ spread_fraction)``; ``std_fraction`` defaults to ``spread_fraction``).
      ``radius_min == radius_max`` is a monodisperse packing.
    * ``table``: discrete ``radii`` with ``number_fractions`` or ``mass_fractions`` (sum 1 within
      1e-3; normalised on use). Mass fractions become number fractions ``∝ w_i / r_i³``.
    """

    kind: str
    radius_mean: float | None = None
    spread_fraction: float | None = None
    std_fraction: float | None = None
    radius_min: float | None = None
    radius_max: float | None = None
    radii: tuple[float, ...] = ()
    number_fractions: tuple[float, ...] | None = None
    mass_fractions: tuple[float, ...] | None = None
    source: str = field(default="size distribution", compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.kind == "truncated_gaussian":
            if self.std_fraction is None and self.spread_fraction is not None:
                object.__setattr__(self, "std_fraction", self.spread_fraction)
            if self.radius_mean is not None and self.spread_fraction is not None:
                if self.radius_min is None:
                    object.__setattr__(self, "radius_min", self.radius_mean * (1.0 - self.spread_fraction))
                if self.radius_max is None:
                    object.__setattr__(self, "radius_max", self.radius_mean * (1.0 + self.spread_fraction))
        for name in ("radii", "number_fractions", "mass_fractions"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, tuple(float(v) for v in value))
        self.validate()

    def _spec(self, attribute: str) -> KeySpec:
        return next(s for s in SCHEMA if s.section == _SIZE and s.attribute == attribute)

    def validate(self) -> None:
        src = self.source
        kind_spec = self._spec("kind")
        if self.kind not in SIZE_KINDS:
            raise _fail(src, kind_spec.path, _fmt(self.kind), "unknown kind", kind_spec.allowed())
        if self.kind == "truncated_gaussian":
            for name in ("radius_mean", "spread_fraction", "std_fraction", "radius_min", "radius_max"):
                _check_number(src, self._spec(name), getattr(self, name))
            lo, mean, hi = self.radius_min, self.radius_mean, self.radius_max
            if not lo <= mean:
                spec = self._spec("radius_min")
                raise _fail(src, spec.path, _fmt(_card_number(lo, spec)), "above the mean radius",
                            f"<= radius_mean_mm = {_fmt(_card_number(mean, spec))} mm (the bounds contain the mean)")
            if not mean <= hi:
                spec = self._spec("radius_max")
                raise _fail(src, spec.path, _fmt(_card_number(hi, spec)), "below the mean radius",
                            f">= radius_mean_mm = {_fmt(_card_number(mean, spec))} mm (the bounds contain the mean)")
            if lo < hi and self.std_fraction <= 0.0:
                spec = self._spec("std_fraction")
                raise _fail(src, spec.path, _fmt(self.std_fraction), "zero spread between distinct bounds",
                            "a number > 0 (or radius_spread_fraction = 0 for equal spheres)")
        else:
            radii_spec = self._spec("radii")
            if not self.radii:
                raise _fail(src, radii_spec.path, "(missing)", "required key missing",
                            "a list of radii in mm")
            for radius in self.radii:
                _check_number(src, radii_spec, radius)
            given = [(n, v) for n, v in (("number_fractions", self.number_fractions),
                                         ("mass_fractions", self.mass_fractions)) if v is not None]
            if len(given) != 1:
                spec = self._spec("number_fractions")
                value = "(both)" if given else "(missing)"
                raise _fail(src, f"{_SIZE}.number_fraction | mass_fraction", value,
                            "give exactly one of number_fraction, mass_fraction", spec.allowed())
            name, values = given[0]
            spec = self._spec(name)
            if len(values) != len(self.radii):
                raise _fail(src, spec.path, _fmt(list(values)), f"{len(values)} values for {len(self.radii)} radii",
                            "one fraction per radius in radius_mm")
            for value in values:
                _check_number(src, spec, value)
            total = math.fsum(values)
            if abs(total - 1.0) > FRACTION_SUM_TOLERANCE:
                raise _fail(src, spec.path, _fmt(list(values)), f"the fractions sum to {total:.6g}",
                            f"fractions that sum to 1 (within {FRACTION_SUM_TOLERANCE:g})")

    # -- derived ------------------------------------------------------------------------------
    @property
    def bounds(self) -> tuple[float, float]:
        """Smallest and largest radius a sample can contain (m)."""
        if self.kind == "table":
            return min(self.radii), max(self.radii)
        return self.radius_min, self.radius_max

    def _gaussian(self):
        sigma = self.std_fraction * self.radius_mean
        return truncnorm((self.radius_min - self.radius_mean) / sigma,
                         (self.radius_max - self.radius_mean) / sigma, loc=self.radius_mean, scale=sigma)

    def _table_probabilities(self) -> np.ndarray:
        radii = np.asarray(self.radii)
        if self.number_fractions is not None:
            p = np.asarray(self.number_fractions)
        else:
            p = np.asarray(self.mass_fractions) / power(radii, 3)
        return p / p.sum()

    @property
    def is_monodisperse(self) -> bool:
        lo, hi = self.bounds
        return lo == hi

    def radius_moment(self, order: int) -> float:
        """``E[r^order]`` of the distribution (m^order)."""
        if self.is_monodisperse:
            return self.bounds[0] ** order
        if self.kind == "table":
            return float(np.sum(self._table_probabilities() * power(self.radii, order)))
        return float(self._gaussian().moment(order))

    def mean_radius(self) -> float:
        """Number-mean radius of the (truncated) distribution (m)."""
        return self.radius_moment(1)

    def std_radius(self) -> float:
        """Standard deviation of the radius of the (truncated) distribution (m)."""
        return math.sqrt(max(self.radius_moment(2) - self.radius_moment(1) ** 2, 0.0))

    def sample(self, count: int, rng: np.random.Generator | int | None = None) -> np.ndarray:
        """``count`` radii (m) drawn from the distribution with ``rng`` (a Generator or a seed)."""
        count = int(count)
        if count < 0:
            raise InputError(f"{self.source}: sample size = {count}: negative; allowed an integer >= 0")
        rng = np.random.default_rng(rng)
        if self.is_monodisperse:
            return np.full(count, self.bounds[0])
        if self.kind == "table":
            return rng.choice(np.asarray(self.radii), size=count, p=self._table_probabilities())
        sigma = self.std_fraction * self.radius_mean
        # inverse transform with SciPy's compiled ndtr/ndtri and plain arithmetic: the same
        # bits on every host (module docstring); one uniform a radius, as truncnorm.rvs drew
        low = ndtr((self.radius_min - self.radius_mean) / sigma)
        high = ndtr((self.radius_max - self.radius_mean) / sigma)
        radii = self.radius_mean + sigma * ndtri(low + rng.uniform(size=count) * (high - low))
        return np.clip(radii, self.radius_min, self.radius_max)


@dataclass(frozen=True)
class ReferenceResults:
    """Laboratory (and published DEM) results the reports compare with. Optional on a card.

    ``consolidation_stress_pa`` is the σ_pre of the reference tests (Pa);
    ``jenike_internal_friction_deg`` the laboratory φ (seed: Jenike shear tester);
    ``dem_internal_friction_deg`` the source's own DEM result; ``simulation_time_step_s``
    the source's DEM time step (shown by ``--explain``, never used); ``bulk_density_min`` and
    ``bulk_density_max`` (kg/m³) the range of the laboratory bulk density over the stresses of
    its tests (the seed quotes Report 11040-1's range per moisture content, not the stress of
    each value), set beside the simulated ρb in ``run.json`` and the report.
    """

    source: str = ""
    moisture_content_percent: float | None = None
    consolidation_stress_pa: float | None = None
    jenike_internal_friction_deg: float | None = None
    dem_internal_friction_deg: float | None = None
    bulk_density_min: float | None = None
    bulk_density_max: float | None = None
    simulation_time_step_s: float | None = None
    card_path: str = field(default="reference", compare=False, repr=False)

    def __post_init__(self) -> None:
        for spec in SCHEMA:
            if spec.section == "reference" and spec.kind == "number":
                _check_number(self.card_path, spec, getattr(self, spec.attribute))
        low, high = self.bulk_density_min, self.bulk_density_max
        if low is not None and high is not None and high < low:
            raise _fail(self.card_path, "reference.bulk_density_max_kg_m3", _fmt(high), "below the minimum",
                        f">= reference.bulk_density_min_kg_m3 = {_fmt(low)} kg/m^3")


# ---- the material -------------------------------------------------------------------------------
_MATERIAL_SECTIONS = ("", "particles", "contact", "walls")


@dataclass(frozen=True)
class Material:
    """A validated material card. SI units (m, kg/m^3, Pa, N/m^n) unless a name says otherwise.

    Build it with :meth:`from_yaml` or :meth:`from_dict`; direct construction and
    :meth:`with_` validate the same ranges and cross-field rules. ``k1``/``k2`` of ``None`` are
    derived (:attr:`loading_stiffness`, :attr:`unloading_stiffness`; see the module notes);
    ``wall_rolling_friction`` of ``None`` is the particle ``mu_r``. ``card_path`` names the
    file in messages.
    """

    name: str
    density: float  # kg/m^3
    youngs_modulus: float  # Pa
    poisson_ratio: float
    size_distribution: SizeDistribution
    law: str  # mepa | hertz | linear
    restitution: float
    mu_s: float
    mu_r: float
    wall_friction: float
    base_friction: float
    description: str = ""
    source: str = ""
    n: float | None = None
    k1: float | None = None  # N/m^n
    k2: float | None = None  # N/m^n
    k_adh: float | None = None  # N/m^n
    kn: float | None = None  # N/m
    kt: float | None = None  # N/m
    kappa_t: float = 1.0
    rolling_damping: float = 0.0
    friction_load: str = "elastic"
    plastic_limit: float = 0.0
    filling_adhesion_fraction: float = 1.0
    wall_rolling_friction: float | None = None
    wall_adhesion_fraction: float = 0.0
    wall_youngs_modulus: float | None = None  # Pa
    wall_poisson_ratio: float | None = None
    reference: ReferenceResults | None = None
    # provenance written by ``shearlab calibrate`` (target, tolerance, fidelity, residual,
    # evaluations); kept and written back, never used by the simulation
    calibration: dict | None = field(default=None, compare=False, repr=False)
    card_path: str = field(default="<material>", compare=False, repr=False)

    # -- construction ----------------------------------------------------------------------------
    def __post_init__(self) -> None:
        self._validate()

    @classmethod
    def from_yaml(cls, path: str | Path) -> "Material":
        """Read and validate a card. Any problem raises :class:`InputError` (one line)."""
        path = Path(path)
        return cls.from_dict(read_card(path), source=str(path))

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> "Material":
        """Validate a card given as nested dicts (the YAML's structure, card units)."""
        return _CardParser(source).material(data)

    def to_dict(self) -> dict:
        """The card as nested dicts in card units: ``from_dict(m.to_dict()) == m``."""
        return _card_dict(self)

    def with_(self, **changes) -> "Material":
        """A validated copy with some attributes changed (SI), e.g. ``with_(k_adh=4e8)``."""
        unknown = [k for k in changes if k not in {f.name for f in fields(self)}]
        if unknown:
            names = [f.name for f in fields(self)]
            hint = difflib.get_close_matches(unknown[0], names, n=1)
            raise InputError(f"{self.card_path}: with_({unknown[0]}=...): unknown attribute"
                             + (f"; did you mean {hint[0]!r}?" if hint else "")
                             + f"; allowed {', '.join(names)}")
        return replace(self, **changes)

    # -- validation ----------------------------------------------------------------------------------
    def _validate(self) -> None:
        src = self.card_path
        for spec in SCHEMA:
            if spec.section not in _MATERIAL_SECTIONS or spec.kind != "number":
                continue
            if spec.laws and self.law not in spec.laws:
                continue
            _check_number(src, spec, getattr(self, spec.attribute))
        for spec in (_SPEC_BY_PATH["name"],):
            if not isinstance(self.name, str) or not self.name.strip() or "\n" in self.name:
                raise _fail(src, spec.path, _fmt(self.name), "empty or not one line", "a non-empty text on one line")
        law_spec = _SPEC_BY_PATH["contact.law"]
        if self.law not in CONTACT_LAWS:
            raise _fail(src, law_spec.path, _fmt(self.law), "unknown contact law", law_spec.allowed())
        if not isinstance(self.size_distribution, SizeDistribution):
            raise _fail(src, _SIZE, _fmt(self.size_distribution), "not a size distribution",
                        "a SizeDistribution")
        if self.law == "mepa":
            self._validate_mepa()
        ref = self.reference
        if ref is not None and ref.bulk_density_max is not None and ref.bulk_density_max >= self.density:
            raise _fail(src, "reference.bulk_density_max_kg_m3", _fmt(ref.bulk_density_max),
                        "at or above the particle density",
                        f"< particles.density_kg_m3 = {_fmt(self.density)} kg/m^3 (a bulk has voids)")

    def _validate_mepa(self) -> None:
        src = self.card_path
        k1_spec = _SPEC_BY_PATH["contact.k1_n_per_m_pow_n"]
        k2_spec = _SPEC_BY_PATH["contact.k2_n_per_m_pow_n"]
        if self.k2 is None and self.n != 1.5:
            raise _fail(src, k2_spec.path, "(missing)", f"cannot be derived for n = {_fmt(self.n)}",
                        "a number > 0 N/m^n; it is derived from E, ν, R (Hertz, N/m^1.5) only when n = 1.5")
        k1, k2 = self.loading_stiffness, self.unloading_stiffness
        if k2 < k1:
            if self.k2 is not None:
                raise _fail(src, k2_spec.path, _fmt(self.k2), "below k1",
                            f">= contact.k1_n_per_m_pow_n = {_fmt(k1)} N/m^n (unloading is stiffer than loading)")
            raise _fail(src, k1_spec.path, _fmt(self.k1), "above k2",
                        f"<= k2 = {_fmt(k2)} N/m^n (derived from E, ν, R: 4/3 E* sqrt(R*))")

    # -- stiffness -------------------------------------------------------------------------------------
    @property
    def k2_is_derived(self) -> bool:
        return self.law == "mepa" and self.k2 is None

    @property
    def k1_is_derived(self) -> bool:
        return self.law == "mepa" and self.k1 is None

    def hertz_reference_coefficient(self) -> float:
        """``4/3 E* sqrt(R*)`` (N/m^1.5) of two mean-size spheres, ``R* = r_mean / 2``."""
        return hertz_coefficient(self.youngs_modulus, self.poisson_ratio,
                                 self.size_distribution.mean_radius() / 2.0)

    @property
    def unloading_stiffness(self) -> float | None:
        """MEPA k2 (N/m^n): the card's value, or the Hertz coefficient of the mean spheres."""
        if self.law != "mepa":
            return None
        return self.k2 if self.k2 is not None else self.hertz_reference_coefficient()

    @property
    def loading_stiffness(self) -> float | None:
        """MEPA k1 (N/m^n): the card's value, or k2 / 5 (the seed's rule)."""
        if self.law != "mepa":
            return None
        return self.k1 if self.k1 is not None else self.unloading_stiffness / 5.0

    # -- contact laws for the engine -------------------------------------------------------------------
    def contact_law(self) -> ContactLaw:
        """The particle-particle :class:`ContactLaw` (SI)."""
        common = dict(restitution=self.restitution, mu_s=self.mu_s, mu_r=self.mu_r,
                      rolling_damping=self.rolling_damping, friction_load=self.friction_load,
                      source=f"{self.card_path}: contact")
        if self.law == "mepa":
            return ContactLaw("mepa", k1=self.loading_stiffness, k2=self.unloading_stiffness,
                              k_adh=self.k_adh, n=self.n, kappa_t=self.kappa_t,
                              plastic_limit=self.plastic_limit, **common)
        if self.law == "hertz":
            return ContactLaw("hertz", youngs_modulus=self.youngs_modulus, poisson_ratio=self.poisson_ratio,
                              **common)
        return ContactLaw("linear", kn=self.kn, kt=self.kt, kappa_t=self.kappa_t, **common)

    def filling_contact_law(self) -> ContactLaw:
        """The particle-particle law during filling: ``k_adh × filling_adhesion_fraction``."""
        law = self.contact_law()
        if self.law != "mepa":
            return law
        return law.with_(k_adh=self.k_adh * self.filling_adhesion_fraction)

    def with_stiffness_scale(self, scale: float) -> "Material":
        """The card with k1, k2 and k_adh all × ``scale`` (the fidelity rule that keeps the
        pull-off force per contact; see ``shearlab.fidelity``), and a plastic limit φf ×
        ``scale^(-1/n)`` (which keeps the force at which it caps). Other laws are returned as
        they are."""
        if scale == 1.0 or self.law != "mepa":
            return self
        # a plastic limit caps x_p = δp^n; the same capped pull-off force at stiffness × s
        # needs x_p × 1/s, so φf × s^(-1/n)
        return self.with_(k1=self.loading_stiffness * scale, k2=self.unloading_stiffness * scale,
                          k_adh=self.k_adh * scale, plastic_limit=self.plastic_limit * scale ** (-1.0 / self.n))

    def wall_law(self, kind: str) -> ContactLaw:
        """The particle-wall law: ``'wall'`` (inner and outer cylinders) or ``'base'``/``'lid'``.

        The particle-particle law with the wall's μs (``wall_friction`` or ``base_friction``),
        the wall μr (default the particle μr) and ``k_adh × wall_adhesion_fraction`` (default 0:
        no adhesion to walls). Hertz: walls of ``wall_youngs_modulus``/``wall_poisson_ratio``
        (default the particle material).
        """
        if kind not in WALL_KINDS:
            raise InputError(f"{self.card_path}: wall kind = {kind!r}: unknown; allowed one of "
                             + ", ".join(WALL_KINDS))
        mu_s = self.wall_friction if kind == "wall" else self.base_friction
        mu_r = self.mu_r if self.wall_rolling_friction is None else self.wall_rolling_friction
        changes: dict[str, Any] = dict(mu_s=mu_s, mu_r=mu_r, source=f"{self.card_path}: walls ({kind})")
        if self.law == "mepa":
            changes["k_adh"] = self.k_adh * self.wall_adhesion_fraction
        if self.law == "hertz":
            changes["wall_youngs_modulus"] = self.wall_youngs_modulus
            changes["wall_poisson_ratio"] = self.wall_poisson_ratio
        return self.contact_law().with_(**changes)

    # -- particles ---------------------------------------------------------------------------------------
    def sample_radii(self, count: int, rng: np.random.Generator | int | None = None) -> np.ndarray:
        """``count`` particle radii (m) from the card's size distribution."""
        return self.size_distribution.sample(count, rng)

    def particle_volume_mean(self) -> float:
        """Mean sphere volume ``4/3 π E[r³]`` of the distribution (m^3)."""
        return 4.0 / 3.0 * math.pi * self.size_distribution.radius_moment(3)

    def particle_mass_mean(self) -> float:
        """Mean particle mass ``ρ × mean volume`` (kg)."""
        return self.density * self.particle_volume_mean()

    def particle_count(self, inner_radius_m: float = STANDARD_INNER_RADIUS_M,
                       outer_radius_m: float = STANDARD_OUTER_RADIUS_M,
                       fill_height_m: float = STANDARD_FILL_HEIGHT_M,
                       solid_fraction: float = STANDARD_SOLID_FRACTION) -> int:
        """Spheres an annular cell holds: ``φ π (Ro² - Ri²) H / mean volume`` (rounded).

        The defaults are the standard cell of ``../shared/DESIGN.md`` (Ri 50 mm, Ro 100 mm,
        fill height 40 mm, solid fraction 0.58); the ring-shear code passes its own cell.
        """
        volume = annulus_volume(inner_radius_m, outer_radius_m, fill_height_m)
        if not 0.0 < solid_fraction < 0.75:
            raise InputError(f"solid fraction = {solid_fraction!r}: out of range; allowed 0 < value < 0.75")
        return int(round(solid_fraction * volume / self.particle_volume_mean()))

    # -- derived values ----------------------------------------------------------------------------------
    def time_step(self, max_stress_pa: float | None = None,
                  impact_speed_m_s: float = DEFAULT_IMPACT_SPEED_M_S) -> TimeStepEstimate:
        """The engine's stable step for this card's particles (smallest and largest) and laws.

        ``max_stress_pa`` defaults to the card's reference consolidation stress, else 100 kPa;
        ``impact_speed_m_s`` (default 1 m/s: a fall of about 5 cm while filling).
        """
        if max_stress_pa is None:
            max_stress_pa = self.default_load_pa()
        radius = np.array(self.size_distribution.bounds)
        mass = self.density * sphere_volume(radius)
        laws = [self.contact_law(), self.wall_law("wall"), self.wall_law("base")]
        return estimate_time_step(laws, radius, mass, max_stress=max_stress_pa, impact_speed=impact_speed_m_s)

    @property
    def has_reference_load(self) -> bool:
        return self.reference is not None and self.reference.consolidation_stress_pa is not None

    def default_load_pa(self) -> float:
        """The card's reference consolidation stress (Pa), else 100 kPa."""
        return self.reference.consolidation_stress_pa if self.has_reference_load else DEFAULT_LOAD_PA

    def rayleigh_time(self) -> float:
        """``t_R = π R sqrt(ρ/G) / (0.1631 ν + 0.8766)`` at the smallest radius (s), from E and ν
        whatever the contact law (REFERENCES §3)."""
        material_law = ContactLaw("hertz", youngs_modulus=self.youngs_modulus, poisson_ratio=self.poisson_ratio,
                                  source=f"{self.card_path}: particles")
        return rayleigh_time(self.size_distribution.bounds[0], self.density, material_law)

    def derived(self, inner_radius_m: float = STANDARD_INNER_RADIUS_M,
                outer_radius_m: float = STANDARD_OUTER_RADIUS_M,
                fill_height_m: float = STANDARD_FILL_HEIGHT_M,
                solid_fraction: float = STANDARD_SOLID_FRACTION,
                max_stress_pa: float | None = None,
                impact_speed_m_s: float = DEFAULT_IMPACT_SPEED_M_S) -> "DerivedValues":
        """The values ``shearlab validate --explain`` prints (cell and load as arguments)."""
        load = self.default_load_pa() if max_stress_pa is None else max_stress_pa
        step = self.time_step(load, impact_speed_m_s)
        step_load_only = self.time_step(load, 0.0)
        return DerivedValues(
            law=self.law,
            k1=self.loading_stiffness, k1_is_derived=self.k1_is_derived,
            k2=self.unloading_stiffness, k2_is_derived=self.k2_is_derived,
            n=self.n if self.law == "mepa" else None,
            hertz_coefficient=self.hertz_reference_coefficient(),
            k_adh=self.k_adh if self.law == "mepa" else None,
            filling_k_adh=self.k_adh * self.filling_adhesion_fraction if self.law == "mepa" else None,
            friction_load=self.friction_load,
            plastic_limit=self.plastic_limit if self.law == "mepa" else 0.0,
            radius_min=self.size_distribution.bounds[0], radius_max=self.size_distribution.bounds[1],
            radius_mean=self.size_distribution.mean_radius(), radius_std=self.size_distribution.std_radius(),
            particle_volume_mean=self.particle_volume_mean(), particle_mass_mean=self.particle_mass_mean(),
            cell_inner_radius=inner_radius_m, cell_outer_radius=outer_radius_m, cell_fill_height=fill_height_m,
            solid_fraction=solid_fraction,
            particle_count=self.particle_count(inner_radius_m, outer_radius_m, fill_height_m, solid_fraction),
            load=load, load_is_reference=max_stress_pa is None and self.has_reference_load,
            impact_speed=impact_speed_m_s, time_step=step, time_step_load_only=step_load_only,
            dt_default=DEFAULT_DT_SAFETY * step.dt_limit,
            rayleigh_time=self.rayleigh_time(),
            source_time_step=None if self.reference is None else self.reference.simulation_time_step_s,
            particle_density=self.density,
            lab_bulk_density=None if self.reference is None
            else (self.reference.bulk_density_min, self.reference.bulk_density_max),
        )


def annulus_volume(inner_radius_m: float, outer_radius_m: float, height_m: float) -> float:
    """``π (Ro² - Ri²) H`` (m^3); refuses a degenerate annulus."""
    if not (0.0 <= inner_radius_m < outer_radius_m and height_m > 0.0):
        raise InputError(f"cell: radii {inner_radius_m!r}, {outer_radius_m!r} m, height {height_m!r} m: "
                         "allowed 0 <= inner radius < outer radius and height > 0")
    return math.pi * (outer_radius_m**2 - inner_radius_m**2) * height_m


@dataclass(frozen=True)
class DerivedValues:
    """Values derived from a card (SI) and the cell/load they were computed for."""

    law: str
    k1: float | None
    k1_is_derived: bool
    k2: float | None
    k2_is_derived: bool
    n: float | None
    hertz_coefficient: float  # N/m^1.5, 4/3 E* sqrt(R*) of two mean spheres
    k_adh: float | None
    filling_k_adh: float | None
    friction_load: str
    plastic_limit: float
    radius_min: float
    radius_max: float
    radius_mean: float
    radius_std: float
    particle_volume_mean: float
    particle_mass_mean: float
    cell_inner_radius: float
    cell_outer_radius: float
    cell_fill_height: float
    solid_fraction: float
    particle_count: int
    load: float
    load_is_reference: bool
    impact_speed: float
    time_step: TimeStepEstimate  # load and impact
    time_step_load_only: TimeStepEstimate  # the load alone (no impact)
    dt_default: float
    rayleigh_time: float
    source_time_step: float | None
    particle_density: float = 0.0
    lab_bulk_density: tuple[float | None, float | None] | None = None  # kg/m^3 (lowest, highest)

    def rows(self) -> list[tuple[str, str, str, str]]:
        """``(quantity, value, unit, note)`` rows for the ``--explain`` table."""
        rows: list[tuple[str, str, str, str]] = []

        def add(quantity, value, unit, note=""):
            rows.append((quantity, value if isinstance(value, str) else f"{value:.4g}", unit, note))

        if self.law == "mepa":
            unit = f"N/m^{self.n:g}"
            add("k2 (unloading/reloading)", self.k2, unit,
                "derived: 4/3 E* sqrt(R*), R* = r_mean/2" if self.k2_is_derived else "given on the card")
            add("k1 (virgin loading)", self.k1, unit, "derived: k2 / 5" if self.k1_is_derived else "given on the card")
            add("k2 / (4/3 E* sqrt(R*))", self.k2 / self.hertz_coefficient, "-",
                f"Hertz coefficient of two mean spheres = {self.hertz_coefficient:.4g} N/m^1.5")
            add("k_adh / k2", self.k_adh / self.k2, "-")
            add("k_adh while filling", self.filling_k_adh, unit, "filling_adhesion_fraction x k_adh")
            if self.plastic_limit:
                add("plastic limit phi_f", self.plastic_limit, "-",
                    "delta_p <= phi_f 2R* (Luding): at 2R* = r_mean, "
                    f"{self.plastic_limit * self.radius_mean * 1e3:.3g} mm")
        add("friction load N (sliding and rolling caps)", self.friction_load, "-", FRICTION_LOAD_RULES[self.friction_load])
        add("radius range", f"{self.radius_min * 1e3:.4g} .. {self.radius_max * 1e3:.4g}", "mm")
        add("radius mean / std (sampled distribution)",
            f"{self.radius_mean * 1e3:.4g} / {self.radius_std * 1e3:.4g}", "mm")
        add("mean particle volume", self.particle_volume_mean, "m^3")
        add("mean particle mass", self.particle_mass_mean, "kg")
        cell = (f"Ri {self.cell_inner_radius * 1e3:g} mm, Ro {self.cell_outer_radius * 1e3:g} mm, "
                f"fill {self.cell_fill_height * 1e3:g} mm, solid fraction {self.solid_fraction:g}")
        add("particles in the cell", str(self.particle_count), "-", cell)
        load_note = "the card's consolidation stress" if self.load_is_reference else "stated load"
        add("load for the time step", self.load / 1e3, "kPa",
            f"{load_note}; force chain 5 sigma d^2, impact {self.impact_speed:g} m/s")
        step = self.time_step
        add("largest overlap (load or impact)", step.max_overlap, "m", f"{step.max_overlap / self.radius_min:.2%} of r_min")
        add("stiffest branch k_max", step.max_stiffness, "N/m")
        governed = ("the load" if step.dt_limit >= self.time_step_load_only.dt_limit
                    else f"the impact at {self.impact_speed:g} m/s")
        add("stable time step dt_limit", step.dt_limit, "s", f"0.17 sqrt(m_min / k_max); governed by {governed}")
        add("dt_limit under the load alone", self.time_step_load_only.dt_limit, "s",
            f"overlap {self.time_step_load_only.max_overlap:.3g} m")
        add("default time step", self.dt_default, "s", f"{DEFAULT_DT_SAFETY:g} x dt_limit")
        add("Rayleigh time t_R", self.rayleigh_time, "s", f"dt_limit = {step.dt_limit / self.rayleigh_time:.3g} t_R")
        if self.source_time_step is not None:
            add("time step of the source", self.source_time_step, "s",
                f"dt_limit / source = {step.dt_limit / self.source_time_step:.3g}")
        known = [v for v in (self.lab_bulk_density or ()) if v is not None]
        if known:
            values = " .. ".join(f"{v:.5g}" for v in known)
            fractions = " .. ".join(f"{v / self.particle_density:.3g}" for v in known)
            add("laboratory bulk density (reference)", values, "kg/m^3",
                f"solid fraction {fractions} (the particle count above assumes {self.solid_fraction:g})")
        return rows

    def table(self) -> str:
        """The rows as an aligned plain-text table."""
        rows = [("quantity", "value", "unit", "note")] + self.rows()
        widths = [max(len(r[k]) for r in rows) for k in range(3)]
        return "\n".join(f"{r[0].ljust(widths[0])}  {r[1].rjust(widths[1])}  {r[2].ljust(widths[2])}  {r[3]}".rstrip()
                         for r in rows)


# ---- parsing a card dict ----------------------------------------------------------------------------
class _CardParser:
    """Structure, key and type checks of a card dict; ranges are checked by the dataclasses."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path, value, problem, allowed) -> InputError:
        return _fail(self.source, path, value, problem, allowed)

    def section(self, data: dict, path: str, required: bool = True) -> dict | None:
        key = path.rpartition(".")[2]
        value = data.get(key)
        if value is None:
            if key in data or required:
                raise self.fail(path, "(missing)" if key not in data else "(empty)",
                                "required section missing" if required else "empty section",
                                f"a mapping of the {path} keys")
            return None
        if not isinstance(value, dict):
            raise self.fail(path, _fmt(value), "not a mapping", f"a mapping of the {path} keys")
        return value

    def check_keys(self, data: dict, path: str, specs: list[KeySpec], subsections: tuple[str, ...],
                   other_scope: dict[str, KeySpec]) -> None:
        """Unknown keys: a wrong unit suffix, a key of another law/kind, or a misspelling."""
        allowed = [s.key for s in specs] + list(subsections)
        for key in data:
            where = f"{path}.{key}" if path else str(key)
            if not isinstance(key, str):
                raise self.fail(where, _fmt(data[key]), "a key must be a text", "keys: " + ", ".join(allowed))
            if key in allowed:
                continue
            value = _fmt(data[key])
            if key in other_scope:
                spec = other_scope[key]
                scope = (f"law {' or '.join(spec.laws)}" if spec.laws else f"kind {' or '.join(spec.kinds)}")
                raise self.fail(where, value, f"only for {scope}", "keys here: " + ", ".join(allowed))
            for spec in specs:  # same quantity, another unit
                stem = spec.key[: -len(_unit_suffix(spec.key))] if _unit_suffix(spec.key) else None
                if stem and key.startswith(stem) and key != spec.key:
                    raise self.fail(where, value, f"wrong unit '{key[len(stem):].lstrip('_')}'",
                                    f"{spec.key} in {spec.unit}: {spec.allowed()}")
            hint = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
            problem = "unknown key" + (f"; did you mean '{hint[0]}'?" if hint else "")
            raise self.fail(where, value, problem, "keys here: " + ", ".join(allowed))

    def value(self, data: dict, spec: KeySpec) -> Any:
        """One key's value, type-checked and converted to SI (None when absent)."""
        raw = data.get(spec.key)
        if raw is None:
            if spec.required:
                raise self.fail(spec.path, "(missing)" if spec.key not in data else "(empty)",
                                "required key missing", spec.allowed())
            return None
        if spec.kind == "text":
            if not isinstance(raw, str):
                raise self.fail(spec.path, _fmt(raw), f"wrong type ({type(raw).__name__})", spec.allowed())
            return raw
        if spec.kind == "choice":
            if raw not in spec.choices:
                hint = difflib.get_close_matches(str(raw), spec.choices, n=1)
                problem = "unknown value" + (f"; did you mean '{hint[0]}'?" if hint else "")
                raise self.fail(spec.path, _fmt(raw), problem, spec.allowed())
            return raw
        if spec.kind == "numbers":
            if not isinstance(raw, list) or not raw:
                raise self.fail(spec.path, _fmt(raw), "not a list of numbers", "a list, " + spec.allowed())
            return tuple(self.number(spec, item) for item in raw)
        return self.number(spec, raw)

    def number(self, spec: KeySpec, raw: Any) -> float:
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            unit = f" (the unit {spec.unit} is in the key name, not in the value)" if spec.unit else ""
            raise self.fail(spec.path, _fmt(raw), f"wrong type ({type(raw).__name__})", spec.allowed() + unit)
        value = float(raw)
        if not math.isfinite(value):
            raise self.fail(spec.path, _fmt(raw), "not finite", spec.allowed())
        return value * spec.to_si if spec.to_si != 1.0 else value

    def fields(self, data: dict, specs: list[KeySpec]) -> dict:
        return {spec.attribute: self.value(data, spec) for spec in specs}

    def material(self, data: Any) -> Material:
        if data is None:
            raise self.fail("(top level)", "(empty)", "empty card", "a mapping with name, particles, contact, walls")
        if not isinstance(data, dict):
            raise self.fail("(top level)", _fmt(data), "not a mapping",
                            "a mapping with name, particles, contact, walls")
        contact = self.section(data, "contact")
        law = self.value(contact, _SPEC_BY_PATH["contact.law"])
        particles = self.section(data, "particles")
        size = self.section(particles, _SIZE)
        kind = self.value(size, _SPEC_BY_PATH[f"{_SIZE}.kind"])
        walls = self.section(data, "walls")
        reference = self.section(data, "reference", required=False)
        calibration = data.get("calibration")
        if calibration is not None and not isinstance(calibration, dict):
            raise self.fail("calibration", _fmt(calibration), "not a mapping",
                            "a mapping of provenance (written by shearlab calibrate)")

        def specs_of(section: str) -> tuple[list[KeySpec], dict[str, KeySpec]]:
            inside, other = [], {}
            for spec in SCHEMA:
                if spec.section != section:
                    continue
                if (spec.laws and law not in spec.laws) or (spec.kinds and kind not in spec.kinds):
                    other[spec.key] = spec
                else:
                    inside.append(spec)
            return inside, other

        values: dict[str, Any] = {}
        for path, section_data, subsections in (("", data, ("particles", "contact", "walls", "reference",
                                                             "calibration")),
                                                ("particles", particles, ("size_distribution",)),
                                                ("contact", contact, ()),
                                                ("walls", walls, ())):
            specs, other = specs_of(path)
            self.check_keys(section_data, path, specs, subsections, other)
            values.update(self.fields(section_data, specs))
        size_specs, size_other = specs_of(_SIZE)
        self.check_keys(size, _SIZE, size_specs, (), size_other)
        size_values = self.fields(size, size_specs)
        values["size_distribution"] = SizeDistribution(source=self.source, **size_values)
        if reference is not None:
            ref_specs, _ = specs_of("reference")
            self.check_keys(reference, "reference", ref_specs, (), {})
            reference_values = self.fields(reference, ref_specs)
            if reference_values["source"] is None:
                reference_values["source"] = ""
            values["reference"] = ReferenceResults(card_path=self.source, **reference_values)
        for spec in SCHEMA:  # stated defaults of optional keys
            if spec.attribute in values and values[spec.attribute] is None and spec.default is not None \
                    and spec.section in _MATERIAL_SECTIONS:
                values[spec.attribute] = spec.default
        return Material(card_path=self.source, calibration=calibration, **values)


_UNIT_SUFFIXES = ("_kg_m3", "_gpa", "_mm", "_n_per_m_pow_n", "_n_per_m", "_kpa", "_deg", "_s", "_percent")


def _unit_suffix(key: str) -> str:
    for suffix in _UNIT_SUFFIXES:
        if key.endswith(suffix):
            return suffix
    return ""


# number keys added after runs were checkpointed: left out of a card's dict at their default
_ADDED_LATER = {"contact.plastic_limit_fraction"}


def _card_dict(material: Material) -> dict:
    """Material → card dict (card units); optional values that are absent are left out."""
    card: dict[str, Any] = {}

    def put(spec: KeySpec, value: Any) -> None:
        if value is None or (spec.kind == "text" and value == ""):
            return
        if (spec.kind == "choice" or spec.path in _ADDED_LATER) and not spec.required and value == spec.default:
            return  # a key added at its default leaves the dict, and run identities, as before
        if spec.kind == "number":
            value = _card_number(value, spec)
        elif spec.kind == "numbers":
            value = [_card_number(v, spec) for v in value]
        target = card
        if spec.section:
            for part in spec.section.split("."):
                target = target.setdefault(part, {})
        target[spec.key] = value

    size = material.size_distribution
    for spec in SCHEMA:
        if spec.laws and material.law not in spec.laws:
            continue
        if spec.section == _SIZE:
            if spec.kinds and size.kind not in spec.kinds:
                continue
            put(spec, getattr(size, spec.attribute))
        elif spec.section == "reference":
            if material.reference is not None:
                put(spec, getattr(material.reference, spec.attribute))
        else:
            put(spec, getattr(material, spec.attribute))
    if material.reference is not None:
        card.setdefault("reference", {})
    if material.calibration is not None:
        card["calibration"] = material.calibration
    return card
