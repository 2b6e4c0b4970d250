"""Flow functions over replicas: is a flow property a smooth function of σpre, and do two
materials differ at the same σpre, against the scatter of the filling?

One simulated flow function (a locus per consolidation stress, one filling each) cannot say
whether a jump of τc between two σpre is the material or the filling: DEM packings are
chaotic, and two seeds of one card differ by more than one locus's confidence interval
(``reports/study``). With replicas (the same card and protocol, other seeds) each σpre level
has a mean and a *pure error*, the scatter between fillings, and the classical tests of
regression against replicated data apply:

* **Smoothness** (:func:`lack_of_fit`): the lack-of-fit F test of a polynomial in σpre
  (degree 1, a straight line, by default) against the replicas. With ``k`` levels, ``n_i``
  replicas at level ``i`` and ``N = Σ n_i`` values, least squares of all values on the
  polynomial (``p`` coefficients) gives the fitted ``ŷ_i``; then
  ``SS_lof = Σ n_i (ȳ_i - ŷ_i)²`` on ``k - p`` degrees of freedom,
  ``SS_pe = Σ_i Σ_j (y_ij - ȳ_i)²`` on ``N - k``, and ``F = (SS_lof/(k - p)) / (SS_pe/(N - k))``
  (Montgomery & Runger, *Applied Statistics and Probability for Engineers*, supplement
  S11, "testing for lack of fit"; the NIST/SEMATECH e-Handbook of Statistical Methods applies
  it to replicated calibration data in §4.6.1). A small ``p_value`` says the level means
  depart from the smooth curve by more than the filling scatter explains: a step. The
  largest standardised residual ``(ȳ_i - ŷ_i)/(s_pe/√n_i)`` names the level. A straight
  line by default: the simplest smooth curve, and four to six σpre levels leave few degrees
  of freedom for more (``degree`` chooses another). The loci of one flow function share
  their filling, so the test can take one offset per seed (``blocks="seed"``, a randomised
  block design) out of the pure error.
* **Ranking two materials** (:func:`compare_levels`): at each σpre level shared by both,
  Welch's t on the replica means (unequal variances); with a single replica on one side its
  variance is taken from the other side's (stated in the row), with none on either side no
  test.

Inputs are the ``flow_properties.csv`` tables of the replicas (one row per locus, the
``locus`` label "sigma_pre 10 kPa" naming the nominal level; the measured ``sigma_pre_kpa``
differs from it by the servo's tolerance).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from shearlab.errors import InputError

__all__ = ["OUTPUTS", "LackOfFit", "collect_replicas", "level_summary", "lack_of_fit",
           "compare_levels", "welch_dof"]

#: The flow properties a replica table carries, with their units for reports.
OUTPUTS = {"tau_c_kpa": "τc [kPa]", "phi_lin_deg": "φlin [°]", "phi_e_deg": "φe [°]",
           "sigma_c_kpa": "σc [kPa]", "sigma_1_kpa": "σ1 [kPa]", "ffc": "ffc",
           "rho_b_kg_m3": "ρb [kg/m³]"}
#: A locus whose consolidation circle (through the preshear point, tangent to the locus)
#: reaches tension has no meaningful σ1, φe or ffc (``analysis.locus`` flags it: the preshear
#: point lies below the shear points' locus, φe comes out as 90°); those values of that
#: replica are left out (NaN), its τc, φlin and σc kept.
INVALID_CIRCLE = "sigma_2_not_positive"
CIRCLE_OUTPUTS = ("sigma_1_kpa", "phi_e_deg", "ffc")
_LEVEL = re.compile(r"sigma_pre\s+([0-9.eE+-]+)\s*kPa")


def _nominal(label: str, measured: float, planned=None) -> float:
    """The σpre level a locus was run at: from its label ("sigma_pre 10 kPa", a flow
    function's), else the run's planned σpre (``run.json`` test), else the measured one to
    0.1 kPa."""
    match = _LEVEL.search(str(label))
    if match:
        return float(match.group(1))
    if isinstance(planned, (int, float)) and not isinstance(planned, bool):
        return float(planned)
    return round(float(measured), 1)


def collect_replicas(run_dirs) -> pd.DataFrame:
    """One row per (replica, locus) from the ``flow_properties.csv`` of each run folder:
    ``replica`` (the folder's name), ``seed`` (from its ``run.json`` when there),
    ``sigma_pre_nominal_kpa``, ``flags`` and the :data:`OUTPUTS` columns (σ1, φe and ffc
    left out where the locus is flagged :data:`INVALID_CIRCLE`)."""
    rows = []
    for folder in map(Path, run_dirs):
        table = folder / "flow_properties.csv"
        if not table.is_file():
            raise InputError(f"{folder}: no flow_properties.csv there: allowed the folder of a "
                             f"finished shearlab run (flow function or yield locus)")
        frame = pd.read_csv(table)
        seed = planned = None
        if (folder / "run.json").is_file():
            facts = json.loads((folder / "run.json").read_text())
            seed = facts.get("seed")
            planned = (facts.get("test") or {}).get("sigma_pre_kpa")
        for _, row in frame.iterrows():
            flags = str(row["flags"]) if "flags" in row and pd.notna(row["flags"]) else ""
            values = {key: float(row[key]) if key in row and pd.notna(row[key]) else math.nan
                      for key in ["sigma_pre_kpa", *OUTPUTS]}
            for key in CIRCLE_OUTPUTS if INVALID_CIRCLE in flags.split(";") else ():
                values[key] = math.nan
            rows.append({"replica": folder.name, "seed": seed,
                         "sigma_pre_nominal_kpa": _nominal(row["locus"], row["sigma_pre_kpa"], planned),
                         "flags": flags, **values})
    if not rows:
        raise InputError("no replica runs given: allowed one or more run folders")
    return pd.DataFrame(rows)


def level_summary(replicas: pd.DataFrame, output: str) -> pd.DataFrame:
    """Per σpre level: ``n``, ``mean``, ``sd`` (sample standard deviation, NaN for one
    replica) and ``se`` (sd/√n) of ``output``."""
    groups = replicas.dropna(subset=[output]).groupby("sigma_pre_nominal_kpa")[output]
    table = groups.agg(n="count", mean="mean", sd="std").reset_index()
    table["se"] = table["sd"] / np.sqrt(table["n"])
    return table


def mean_interval(values, level: float = 0.95) -> tuple[float, float]:
    """The two-sided ``level`` interval of the mean of ``values`` (Student's t with n − 1
    degrees of freedom; the replicas independent, their scatter near normal). NaN for fewer
    than two finite values."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size < 2:
        return math.nan, math.nan
    half = float(stats.t.ppf(0.5 + level / 2.0, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    return float(v.mean()) - half, float(v.mean()) + half


@dataclass(frozen=True)
class LackOfFit:
    """The lack-of-fit test of one output (see the module docstring)."""

    output: str
    degree: int
    levels: int
    values: int
    coefficients: tuple  # polynomial in σpre [kPa], highest power first (numpy.polyfit order)
    ss_lack_of_fit: float
    ss_pure_error: float
    dof_lack_of_fit: int
    dof_pure_error: int
    f: float
    p_value: float
    pure_error_sd: float  # the pooled scatter of one replica
    worst_level_kpa: float
    worst_residual_se: float  # (ȳ_i - ŷ_i) / (s_pe/√n_i) at that level
    blocks: str | None = None  # the column whose values got an offset each (None: no blocks)

    def smooth(self, alpha: float = 0.05) -> bool:
        """Whether the level means are consistent with the smooth curve at level ``alpha``."""
        return bool(self.p_value >= alpha)


def _rss(design: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    """Residual sum of squares and residual degrees of freedom of least squares on
    ``design`` (its rank counts, so a redundant column costs nothing)."""
    coefficients, _, rank, _ = np.linalg.lstsq(design, y, rcond=None)
    return float(np.sum((y - design @ coefficients) ** 2)), len(y) - int(rank)


def lack_of_fit(replicas: pd.DataFrame, output: str, degree: int = 1,
                blocks: str | None = None) -> LackOfFit:
    """Lack-of-fit F test of ``output`` against a polynomial of ``degree`` in the nominal σpre.

    As nested least squares: the polynomial (reduced model) against one mean per level (full
    model); ``SS_lof`` is the difference of their residual sums of squares and ``SS_pe`` the
    full model's (the module docstring's sums, for one block). With ``blocks`` (a column,
    ``"seed"``), both models get one offset per block as well: the randomised-block form for
    replicas that share something across levels. The loci of one ``shearlab`` flow function
    share their filling (every locus fills the cell with the run's seed; only consolidation
    and what follows differ), so a seed's filling may raise or lower all its loci together;
    blocking by seed takes that common part out of the pure error instead of counting it as
    scatter between levels.

    Needs more levels than coefficients (``k > degree + 1``) and at least one residual degree
    of freedom left for the pure error; otherwise an :class:`InputError` saying what is missing.
    """
    data = replicas.dropna(subset=[output])
    x = data["sigma_pre_nominal_kpa"].to_numpy(float)
    y = data[output].to_numpy(float)
    levels = np.unique(x)
    k, n_values, p = len(levels), len(y), degree + 1
    if k <= p:
        raise InputError(f"lack of fit of {output}: {k} σpre levels for a degree-{degree} "
                         f"polynomial: allowed at least {p + 1} levels")
    if n_values - k < 1:
        raise InputError(f"lack of fit of {output}: no level has two replicas: allowed two or "
                         f"more seeds at one σpre at least (the pure error)")
    level_columns = np.column_stack([(x == level).astype(float) for level in levels])
    scale = max(float(np.max(np.abs(x))), 1.0)  # powers of σpre/scale keep the design well conditioned
    powers = np.column_stack([(x / scale) ** q for q in range(degree + 1)])
    if blocks is None:
        block_columns = np.ones((n_values, 1))
    else:
        names = data[blocks].to_numpy()
        block_columns = np.column_stack([(names == b).astype(float) for b in pd.unique(names)])
    ss_full, dof_pe = _rss(np.column_stack([block_columns, level_columns]), y)
    ss_reduced, dof_reduced = _rss(np.column_stack([block_columns, powers]), y)
    if dof_pe < 1:
        raise InputError(f"lack of fit of {output}: no degree of freedom left for the pure error "
                         f"with blocks {blocks!r}: allowed more replicas per level")
    ss_pe = ss_full
    ss_lof = max(ss_reduced - ss_full, 0.0)
    dof_lof = dof_reduced - dof_pe
    s_pe = math.sqrt(ss_pe / dof_pe)
    if ss_pe > 1e-24 * max(float(np.sum(y**2)), 1e-300):
        f = (ss_lof / dof_lof) / (ss_pe / dof_pe)
        p_value = float(stats.f.sf(f, dof_lof, dof_pe))
    else:  # identical replicas: any departure is significant, none is not
        f = math.inf if ss_lof > 0.0 else 0.0
        p_value = 0.0 if ss_lof > 0.0 else 1.0
    coefficients = np.polyfit(x, y, degree)  # the curve reported (without block offsets)
    summary = level_summary(data, output)
    fitted = np.polyval(coefficients, summary["sigma_pre_nominal_kpa"].to_numpy(float))
    means = summary["mean"].to_numpy(float)
    counts = summary["n"].to_numpy(float)
    standardised = (means - fitted) / (s_pe / np.sqrt(counts)) if s_pe > 0.0 else np.zeros(k)
    worst = int(np.argmax(np.abs(standardised)))
    return LackOfFit(output=output, degree=degree, levels=k, values=n_values,
                     coefficients=tuple(float(c) for c in coefficients),
                     ss_lack_of_fit=ss_lof, ss_pure_error=ss_pe, dof_lack_of_fit=dof_lof,
                     dof_pure_error=dof_pe, f=float(f), p_value=p_value, pure_error_sd=s_pe,
                     worst_level_kpa=float(summary["sigma_pre_nominal_kpa"].iloc[worst]),
                     worst_residual_se=float(standardised[worst]), blocks=blocks)


def welch_dof(share_a: float, n_a: int, share_b: float, n_b: int) -> float:
    """Welch–Satterthwaite degrees of freedom of a difference of two means, from each side's
    ``share = s²/n`` and its count: ``(a + b)² / (a²/(n_a - 1) + b²/(n_b - 1))`` (Welch 1947,
    *Biometrika* 34, 28–35; the form ``scipy.stats.ttest_ind(equal_var=False)`` uses)."""
    return (share_a + share_b) ** 2 / (share_a**2 / (n_a - 1) + share_b**2 / (n_b - 1))


def compare_levels(first: pd.DataFrame, second: pd.DataFrame, output: str) -> pd.DataFrame:
    """``output`` of two materials' replicas at each shared σpre level: the means, their
    difference ``second - first``, Welch's t and two-sided p, and how the variance was
    taken (``welch``; ``pooled from <side>`` when one side has a single replica)."""
    a, b = level_summary(first, output), level_summary(second, output)
    rows = []
    for level in sorted(set(a["sigma_pre_nominal_kpa"]) & set(b["sigma_pre_nominal_kpa"])):
        ra = a[a["sigma_pre_nominal_kpa"] == level].iloc[0]
        rb = b[b["sigma_pre_nominal_kpa"] == level].iloc[0]
        var_a, var_b = ra["sd"] ** 2, rb["sd"] ** 2
        how = "welch"
        if ra["n"] < 2 and rb["n"] >= 2:
            var_a, how = var_b, "variance of the second"
        elif rb["n"] < 2 and ra["n"] >= 2:
            var_b, how = var_a, "variance of the first"
        row = {"sigma_pre_nominal_kpa": level, "n_first": int(ra["n"]), "n_second": int(rb["n"]),
               "mean_first": ra["mean"], "mean_second": rb["mean"],
               "difference": rb["mean"] - ra["mean"], "t": math.nan, "dof": math.nan,
               "p_value": math.nan, "variance": how}
        if ra["n"] + rb["n"] >= 3 and math.isfinite(var_a) and math.isfinite(var_b):
            sa, sb = var_a / ra["n"], var_b / rb["n"]
            if sa + sb > 0.0:
                row["t"] = row["difference"] / math.sqrt(sa + sb)
                # Welch–Satterthwaite; a borrowed variance keeps its own side's dof
                na = ra["n"] if ra["n"] >= 2 else rb["n"]
                nb = rb["n"] if rb["n"] >= 2 else ra["n"]
                row["dof"] = welch_dof(sa, na, sb, nb)
                row["p_value"] = float(2.0 * stats.t.sf(abs(row["t"]), row["dof"]))
        rows.append(row)
    return pd.DataFrame(rows)
