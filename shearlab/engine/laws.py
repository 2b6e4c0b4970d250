"""Contact laws: pure ``@njit`` kernels, composed per scene, and their Python parameter rows.

Every contact (particle-particle, particle-wall, particle-kinematic particle) goes through
:func:`contact_response`. It composes one law per kind:

* normal: linear spring, Hertz (coefficient form ``k δ^1.5`` or material form
  ``4/3 E* sqrt(R*) δ^1.5``), or MEPA (seed eqs. 1-5, any ``n >= 1``);
* damping: viscous, ``γ_n = α sqrt(m* k_b δ^(n-1))`` (the Tsuji form; constant for n = 1);
* tangential: incremental spring with Coulomb cap and stick-slip (Mindlin stiffness for the
  Hertz material form);
* rolling resistance: Ai et al. (2011) type C elastic-plastic spring-dashpot.

Which laws a scene compiles is decided by *argument types*, not by run-time flags: the
selector arguments ``linear``, ``hertz``, ``mepa``, ``adhesive``, ``tangential``, ``rolling``
are either ``None`` or any non-None object. Numba prunes ``if x is None`` branches on
arguments at compile time, so a frictionless linear scene carries no tangential, rolling or
adhesive code, and each combination is a separate, cacheable specialisation.

Parameters live in one float64 array ``params[row, slot]``: row 0 is particle-particle, one
row per wall follows. The slot names are the module constants below.

MEPA choices the seed leaves open (see ``../shared/REFERENCES.md`` §1), each tested in
``tests/engine/test_laws.py`` (on the kernels) and 4 and 7 also in
``tests/engine/test_dynamics.py`` (in the engine: repeated impacts, restitution):

1. plastic overlap ``δp^n = (1 - k1/k2) δmax^n`` so that ``f2(δmax) = f1(δmax)`` for any n;
2. update order each step: ``δmax <- max(δmax, δ)``, then ``δp``, then the branch rule (4);
3. on the adhesive branch the history follows the current point (Luding 2008, Thakur et al.
   2014): ``x_max = x (k2 + k_adh)/(k2 - k1)`` with ``x = δ^n``, so a reload follows a new k2 line;
4. at ``δ <= 0`` the contact ends and all of its history (normal, tangential, rolling) is
   cleared; a new contact starts on virgin loading (done by the callers);
5. Coulomb and rolling caps use the effective load ``N = max(0, f_hys + k_adh δ^n)``
   (Luding's ``f + k_c δ`` generalised; damping excluded), so a contact in tension can still
   carry friction up to the adhesive pull. The seed's own eq. (6), ``f_t <= μs f_hys``, is
   ``friction_load='hysteretic'``: ``N = max(0, f_hys)``, no friction in tension and
   ``k_adh δ^n`` less of it in compression;
6. tangential stiffness ``k_t = κ n k1 δmax^(n-1)``; ``κ = 1`` at n = 1 is the seed's
   ``k_t = k1``;
7. damping ``-γ_n v_n`` unclamped (adhesion allows tension), with ``k_b`` the coefficient of
   the branch in use: ``k1`` on virgin loading, ``k2`` on the unloading/reloading and the
   adhesive branches;
8. the rolling stiffness ``k_r = 2.25 k_n μ_r² R*²`` (Ai et al. 2011) takes ``k_n`` as the
   elastic (unloading) stiffness at the contact's history, ``n k2 δmax^(n-1)``, not the
   stiffness of the branch in use: a contact near ``δmax`` switches between the k1 and k2
   branches from step to step, and an incremental spring whose stiffness jumps between
   loading and unloading gains energy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from shearlab.engine.jit import kernel

from shearlab.errors import InputError

# ---- parameter slots of a law row -------------------------------------------------------
MU_S = 0  # sliding friction coefficient
MU_R = 1  # rolling friction coefficient
ETA_R = 2  # rolling dashpot ratio (Ai et al. 2011, type C); 0 switches the dashpot off
ALPHA_N = 3  # normal damping factor: gamma_n = ALPHA_N sqrt(m* k_b delta^(n-1))
ALPHA_T = 4  # tangential damping factor: gamma_t = ALPHA_T sqrt(m* k_t)
N_EXP = 5  # exponent n of the normal law
K_N = 6  # linear: normal stiffness (N/m)
K_T = 7  # linear: tangential stiffness (N/m)
HZ_RADIUS = 8  # hertz: 1 for the material form (s = sqrt(R* delta)), 0 for k delta^1.5 (s = sqrt(delta))
HZ_KN = 9  # hertz: f = HZ_KN s delta (4/3 E*, or the coefficient k)
HZ_KT = 10  # hertz: k_t = HZ_KT s (Mindlin 8 G*, or KAPPA_T 1.5 k)
KAPPA_T = 11  # tangential-to-normal stiffness ratio (linear, hertz coefficient form, mepa)
K1 = 12  # mepa: virgin loading coefficient (N/m^n)
K2 = 13  # mepa: unloading/reloading coefficient (N/m^n)
K_ADH = 14  # mepa: adhesive coefficient (N/m^n)
HZ_GN = 15  # hertz: gamma_n = HZ_GN sqrt(m* s) (= ALPHA_N sqrt(HZ_KN))
HZ_GT = 16  # hertz: gamma_t = HZ_GT sqrt(m* s) (= ALPHA_T sqrt(HZ_KT))
FRICTION_LOAD = 17  # which load N caps friction and rolling: one of the LOAD_* codes below
PLASTIC_LIMIT = 18  # mepa: Luding's plastic limit phi_f, delta_p <= phi_f 2 R* (0: none, the seed's law)
N_SLOTS = 19

NORMAL_LAWS = ("linear", "hertz", "mepa")

# codes of the FRICTION_LOAD slot (``ContactLaw.friction_load``), and their rules in words
LOAD_ELASTIC = 0.0
LOAD_TOTAL = 1.0
LOAD_HYSTERETIC = 2.0
FRICTION_LOADS = {"elastic": LOAD_ELASTIC, "total": LOAD_TOTAL, "hysteretic": LOAD_HYSTERETIC}
FRICTION_LOAD_RULES = {
    "elastic": "N = max(0, f_hys + k_adh delta^n) (Luding)",  # choice 5
    "total": "N = |fn|, damping included (LIGGGHTS, Yade)",
    "hysteretic": "N = max(0, f_hys) (the seed's eq. 6)",  # f_t <= μs f_hys
}


# ---- kernels -----------------------------------------------------------------------------
# The kernels take and return scalars (and the parameter row as a tuple): no arrays cross a
# call, so no reference counting enters the hot loop and the threads share no counters.
# History values go in and come back updated; the caller stores them.
HISTORY_WIDTH = 8  # tangential spring (3), rolling spring (3), MEPA x_max and delta_max
H_SX, H_SY, H_SZ, H_MX, H_MY, H_MZ, H_XMAX, H_DMAX = range(HISTORY_WIDTH)


@kernel
def param_tuple(params, row):
    """Row ``row`` of the parameter table as a tuple (passed by value to the law kernels)."""
    return (params[row, 0], params[row, 1], params[row, 2], params[row, 3], params[row, 4],
            params[row, 5], params[row, 6], params[row, 7], params[row, 8], params[row, 9],
            params[row, 10], params[row, 11], params[row, 12], params[row, 13], params[row, 14],
            params[row, 15], params[row, 16], params[row, 17], params[row, 18])


@kernel
def power_n(delta, n):
    """``(delta**n, delta**(n-1))``, the common exponents without ``pow`` (speed)."""
    if n == 1.0:
        return delta, 1.0
    if n == 1.5:
        root = math.sqrt(delta)
        return delta * root, root
    if n == 2.0:
        return delta * delta, delta
    x = delta**n
    return x, x / delta


@kernel
def plastic_cap(p, r_eff):
    """The plastic limit's cap on ``x_p``: ``(φf 2R*)^n`` (``PLASTIC_LIMIT`` = φf > 0)."""
    return power_n(p[PLASTIC_LIMIT] * 2.0 * r_eff, p[N_EXP])[0]


@kernel
def plastic_overlap(p, x_max, r_eff):
    """``x_p = δp^n`` of a MEPA contact with history ``x_max``: choice 1,
    ``(1 - k1/k2) x_max``, capped at ``(φf 2R*)^n`` when the law has Luding's plastic limit
    (``PLASTIC_LIMIT`` = φf > 0; Luding 2008, Granular Matter 10:235, his
    ``δ0 <= φf 2a*``; Yade's ``LudingPhys.DeltPNull``). Past the cap the contact is elastic
    on its k2 line: loading no longer adds plastic overlap, so the pull-off force a history
    holds, ``k_adh k2 x_p/(k2 + k_adh)``, stops growing. Not in the seed (an open choice,
    off by default)."""
    x_p = (1.0 - p[K1] / p[K2]) * x_max
    if p[PLASTIC_LIMIT] > 0.0:
        x_p = min(x_p, plastic_cap(p, r_eff))
    return x_p


@kernel
def normal_force(p, delta, r_eff, m_eff, v_approach, x_max, d_max, hertz, mepa, adhesive):
    """Normal force of one contact in overlap ``delta > 0``.

    ``p`` is the law's parameter row. Returns
    ``(fn, load, kn_tangent, kt, gamma_t, x_max, d_max)``: the total normal force (elastic,
    plastic and adhesive part plus damping; repulsive > 0), the effective load ``N`` for the
    Coulomb and rolling caps (choice 5; damping excluded), the tangent normal stiffness
    ``d f/d delta`` of the branch in use (for the rolling stiffness), the tangential
    stiffness ``k_t`` and dashpot ``γ_t = α_t sqrt(m* k_t)``, and the updated MEPA history
    (``x_max = delta_max^n`` and ``delta_max``; unchanged for the other laws).
    ``v_approach`` is the normal approach speed (> 0 when closing). With neither ``hertz``
    nor ``mepa`` selected the law is linear.
    """
    if mepa is not None:
        n = p[N_EXP]
        k1 = p[K1]
        k2 = p[K2]
        k_adh = 0.0
        if adhesive is not None:
            k_adh = p[K_ADH]
        x, ratio = power_n(delta, n)  # delta^n and delta^(n-1)
        if x >= x_max:  # virgin loading, eq. (1); choice 2: history first
            x_max = x
            d_max = delta
            f = k1 * x
            k_branch = k1
            if p[PLASTIC_LIMIT] > 0.0:
                cap = plastic_cap(p, r_eff)
                if (1.0 - k1 / k2) * x_max > cap:  # past the limit: elastic on the k2 line
                    f = k2 * (x - cap)
                    k_branch = k2
        else:
            x_p = plastic_overlap(p, x_max, r_eff)  # choice 1 (and the plastic limit)
            f = k2 * (x - x_p)  # eq. (2)
            k_branch = k2
            f_adh = -k_adh * x  # eq. (3)
            if f <= f_adh:  # adhesive branch; choice 3: the history follows the point
                f = f_adh
                x_max = x * (k2 + k_adh) / (k2 - k1)
                d_max = x_max ** (1.0 / n)
        load = f + k_adh * x
        if p[FRICTION_LOAD] == LOAD_HYSTERETIC:  # the seed's eq. (6): no friction in tension
            load = f
        if load < 0.0:
            load = 0.0
        # stiffnesses of the tangential and rolling springs from the history, not the branch:
        # they change smoothly (a branch switch would jump them 5x from step to step, and an
        # incremental spring whose stiffness jumps between loading and unloading pumps energy)
        kn_tangent = 0.0
        kt = 0.0
        if d_max > 0.0:
            stiffness = n * x_max / d_max  # n delta_max^(n-1)
            kn_tangent = k2 * stiffness  # elastic (unloading) stiffness at delta_max
            kt = p[KAPPA_T] * k1 * stiffness  # choice 6
        gamma = p[ALPHA_N] * math.sqrt(m_eff * k_branch * ratio)  # choice 7
        gamma_t = p[ALPHA_T] * math.sqrt(m_eff * kt)
        return f + gamma * v_approach, load, kn_tangent, kt, gamma_t, x_max, d_max
    elif hertz is not None:
        # s = sqrt(R* delta) (material form) or sqrt(delta) (coefficient form): every
        # stiffness and dashpot of the law is a constant times s or sqrt(m* s)
        if p[HZ_RADIUS] > 0.0:
            s = math.sqrt(r_eff * delta)
        else:
            s = math.sqrt(delta)
        q = math.sqrt(m_eff * s)
        f = p[HZ_KN] * s * delta
        return (f + p[HZ_GN] * q * v_approach, f, 1.5 * p[HZ_KN] * s, p[HZ_KT] * s,
                p[HZ_GT] * q, x_max, d_max)
    else:
        kn = p[K_N]
        f = kn * delta
        gamma = p[ALPHA_N] * math.sqrt(m_eff * kn)
        gamma_t = p[ALPHA_T] * math.sqrt(m_eff * p[K_T])
        return f + gamma * v_approach, f, kn, p[K_T], gamma_t, x_max, d_max


@kernel
def _rotate_into_plane(x, y, z, nx, ny, nz):
    """Project a history vector onto the plane normal to ``n``, keeping its length.

    The normal turns by a tiny angle per step, so the length lost by the projection,
    ``1 - sqrt(1 - dn²/x²)``, is restored to second order by ``1 + dn²/(2 x²)`` (no sqrt).
    As in LIGGGHTS ``tangential_model_history.h``, the history is projected, not turned
    rigidly with the contact: its part along the axis the normal turns about gains on the
    rest by a factor 1/cos(dθ) a step, a drift of θ dθ / 2 in a turn θ that vanishes with
    the step (tests/engine/test_laws.py).
    """
    x2 = x * x + y * y + z * z
    if x2 > 0.0:
        dn = x * nx + y * ny + z * nz
        scale = 1.0 + 0.5 * dn * dn / x2
        x = (x - dn * nx) * scale
        y = (y - dn * ny) * scale
        z = (z - dn * nz) * scale
    return x, y, z


@kernel
def tangential_force(p, load, kt, gamma_t, nx, ny, nz, vtx, vty, vtz, dt, sx, sy, sz):
    """Incremental tangential spring with Coulomb cap (stick-slip).

    ``(sx, sy, sz)`` is the spring displacement ξ. Each step ξ is rotated into the current
    tangent plane (projected, then rescaled to keep its length), incremented by ``v_t dt``
    and turned into ``F_t = -k_t ξ - γ_t v_t``. When ``|k_t ξ| > μ_s N`` the force is capped
    at ``μ_s N`` and ξ reset to the capped value (the dashpot is off while sliding, as in
    LIGGGHTS ``tangential_model_history.h``). Returns the force on particle i and the new ξ.
    """
    sx, sy, sz = _rotate_into_plane(sx, sy, sz, nx, ny, nz)
    sx += vtx * dt
    sy += vty * dt
    sz += vtz * dt
    fx = -kt * sx
    fy = -kt * sy
    fz = -kt * sz
    f_cap = p[MU_S] * load
    f2 = fx * fx + fy * fy + fz * fz
    if f2 > f_cap * f_cap:
        if f2 > 0.0 and kt > 0.0:
            ratio = f_cap / math.sqrt(f2)
            fx *= ratio
            fy *= ratio
            fz *= ratio
            inv_kt = -1.0 / kt
            return fx, fy, fz, fx * inv_kt, fy * inv_kt, fz * inv_kt
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return fx - gamma_t * vtx, fy - gamma_t * vty, fz - gamma_t * vtz, sx, sy, sz


@kernel
def rolling_torque(p, load, kn_tangent, r_eff, inv_rolling_inertia, nx, ny, nz,
                   wrx, wry, wrz, dt, mx, my, mz):
    """Rolling resistance, Ai et al. (2011) type C (elastic-plastic spring-dashpot).

    ``w_r = ω_i - ω_j`` (its tangential part rolls the contact). The spring torque
    ``M_r = (mx, my, mz)`` grows by ``-k_r w_r dt`` with ``k_r = 2.25 k_n μ_r² R*²``
    (``k_n`` the tangent normal stiffness) and is capped at ``μ_r R* N``; the dashpot
    ``-C_r w_r``, ``C_r = η_r 2 sqrt(I_r k_r)``, acts only below the cap.
    ``1/I_r = 1/(I_i + m_i r_i²) + 1/(I_j + m_j r_j²)`` (Ai et al. eq. 19). Returns the torque
    on particle i (particle j receives the opposite) and the new spring torque.
    """
    # rolling part of the relative rotation: drop the twisting component along n
    wn = wrx * nx + wry * ny + wrz * nz
    wrx -= wn * nx
    wry -= wn * ny
    wrz -= wn * nz
    mx, my, mz = _rotate_into_plane(mx, my, mz, nx, ny, nz)
    mu_r = p[MU_R]
    kr = 2.25 * kn_tangent * mu_r * mu_r * r_eff * r_eff
    mx -= kr * wrx * dt
    my -= kr * wry * dt
    mz -= kr * wrz * dt
    m_cap = mu_r * r_eff * load
    m2 = mx * mx + my * my + mz * mz
    if m2 > m_cap * m_cap:
        if m2 > 0.0:
            ratio = m_cap / math.sqrt(m2)
            mx *= ratio
            my *= ratio
            mz *= ratio
        return mx, my, mz, mx, my, mz
    eta = p[ETA_R]
    if eta > 0.0 and inv_rolling_inertia > 0.0:
        c_r = eta * 2.0 * math.sqrt(kr / inv_rolling_inertia)
        return mx - c_r * wrx, my - c_r * wry, mz - c_r * wrz, mx, my, mz
    return mx, my, mz, mx, my, mz


@kernel(inline="always")
def contact_velocity(nx, ny, nz, lever_i, lever_j, dvx, dvy, dvz, wix, wiy, wiz, wjx, wjy, wjz):
    """Velocity of i relative to j at the contact point, ``dv - l_i ω_i × n - l_j ω_j × n``,
    and its normal component ``v_n`` (< 0 when closing). Inlined into its callers."""
    vcx = dvx - lever_i * (wiy * nz - wiz * ny) - lever_j * (wjy * nz - wjz * ny)
    vcy = dvy - lever_i * (wiz * nx - wix * nz) - lever_j * (wjz * nx - wjx * nz)
    vcz = dvz - lever_i * (wix * ny - wiy * nx) - lever_j * (wjx * ny - wjy * nx)
    return vcx, vcy, vcz, vcx * nx + vcy * ny + vcz * nz


@kernel
def contact_response(p, delta, nx, ny, nz, r_eff, m_eff, inv_rolling_inertia, lever_i, lever_j,
                     dvx, dvy, dvz, wix, wiy, wiz, wjx, wjy, wjz, dt, h,
                     hertz, mepa, adhesive, tangential, rolling):
    """Force and torques of one contact, composed from the selected laws.

    ``n`` points from body j to body i; ``delta > 0`` is the overlap; ``dv = v_i - v_j``
    (centre velocities; for a wall, its surface velocity at the contact point);
    ``lever_i``, ``lever_j`` are the distances from each centre to the contact point; ``h``
    is the contact's history (a tuple of ``HISTORY_WIDTH`` values, slots ``H_*``). Returns
    ``(fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz, fn, h)``: the force on i (j gets minus it),
    the torques on i and on j about their centres, the normal force and the new history.
    """
    vcx, vcy, vcz, vn = contact_velocity(nx, ny, nz, lever_i, lever_j, dvx, dvy, dvz,
                                         wix, wiy, wiz, wjx, wjy, wjz)
    fn, load, kn_tangent, kt, gamma_t, x_max, d_max = normal_force(
        p, delta, r_eff, m_eff, -vn, h[H_XMAX], h[H_DMAX], hertz, mepa, adhesive)
    if p[FRICTION_LOAD] == LOAD_TOTAL:  # the convention of LIGGGHTS and Yade, for comparisons
        load = abs(fn)
    fx = fn * nx
    fy = fn * ny
    fz = fn * nz
    tix = 0.0
    tiy = 0.0
    tiz = 0.0
    tjx = 0.0
    tjy = 0.0
    tjz = 0.0
    sx = h[H_SX]
    sy = h[H_SY]
    sz = h[H_SZ]
    mx = h[H_MX]
    my = h[H_MY]
    mz = h[H_MZ]
    if tangential is not None:
        ftx, fty, ftz, sx, sy, sz = tangential_force(
            p, load, kt, gamma_t, nx, ny, nz, vcx - vn * nx, vcy - vn * ny, vcz - vn * nz, dt,
            sx, sy, sz)
        fx += ftx
        fy += fty
        fz += ftz
        # torque of F_t at the contact point: lever -lever_i n on i, +lever_j n on j (-F_t)
        qx = ny * ftz - nz * fty
        qy = nz * ftx - nx * ftz
        qz = nx * fty - ny * ftx
        tix = -lever_i * qx
        tiy = -lever_i * qy
        tiz = -lever_i * qz
        tjx = -lever_j * qx
        tjy = -lever_j * qy
        tjz = -lever_j * qz
    if rolling is not None:
        rx, ry, rz, mx, my, mz = rolling_torque(
            p, load, kn_tangent, r_eff, inv_rolling_inertia, nx, ny, nz,
            wix - wjx, wiy - wjy, wiz - wjz, dt, mx, my, mz)
        tix += rx
        tiy += ry
        tiz += rz
        tjx -= rx
        tjy -= ry
        tjz -= rz
    return (fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz, fn,
            (sx, sy, sz, mx, my, mz, x_max, d_max))


# The same law compiled to be inlined at Numba's level into its caller (the pair loop,
# step.pair_chunk): LLVM keeps contact_response out of line (it is large and has several
# callers), and the call passes the 18-value parameter row, the history and 19 results
# through memory for every contact. Not usable inside a prange body (Numba's array analysis
# rejects the inlined tuples there), hence two compilations of one function, not a copy.
contact_response_inline = kernel(inline="always")(contact_response.py_func)


@kernel
def mepa_stored_energy(k2, n, delta, x_p):
    """Elastic energy of a MEPA contact at ``delta`` on the k2 line ``f = k2 (δ^n - x_p)``:
    the work it returns when unloaded along that line to zero force at ``δp = x_p^(1/n)``,
    ``k2 [(δ^(n+1) - δp^(n+1))/(n+1) - x_p (δ - δp)]`` (>= 0 on both sides of δp)."""
    d_p = x_p ** (1.0 / n) if x_p > 0.0 else 0.0
    return k2 * ((delta ** (n + 1.0) - d_p ** (n + 1.0)) / (n + 1.0) - x_p * (delta - d_p))


@kernel
def contact_energy(p, delta, nx, ny, nz, r_eff, m_eff, inv_rolling_inertia, lever_i, lever_j,
                   dvx, dvy, dvz, wix, wiy, wiz, wjx, wjy, wjz, dt, h_old, h_new,
                   hertz, mepa, adhesive, tangential, rolling):
    """The energy ledger of one contact in one step (compiled only into ledger scenes).

    Recomputed from the step's inputs and the contact's history before (``h_old``) and
    after (``h_new``) :func:`contact_response`, independently of the force code, so that the
    ledger's closure tests the laws. Returns ``(elastic, damping, friction, plastic,
    stiffening)``:

    * ``elastic``: the energy stored now: normal (linear ``k δ²/2``, Hertz ``2/5 f δ``,
      MEPA :func:`mepa_stored_energy` on its k2 line), tangential spring ``k_t |ξ|²/2`` and
      rolling spring ``|M|²/(2 k_r)``;
    * ``damping``: dashpot work this step, ``γ_n v_n² dt`` plus the tangential and rolling
      dashpots while they act (below their caps);
    * ``friction``: work at the Coulomb and rolling caps this step, the capped force times
      the slip ``|F_cap| (|F_trial| - |F_cap|)/k`` (and the same for the rolling torque);
    * ``plastic``: for MEPA, when the history moved (virgin loading or the adhesive
      branch), the trapezoid work of the elastic-plastic force over the step minus the
      change of stored energy;
    * ``stiffening``: the energy the tangential and rolling springs gain without work when
      their stiffness changes with the overlap (Mindlin ``k_t ∝ sqrt(δ)``, MEPA
      ``k_t ∝ δmax^(n-1)``): ``(k_new - k_old) |ξ|²/2`` and ``|M|² (1/k_r,new - 1/k_r,old)/2``,
      a property of incremental springs (zero for linear springs), booked on its own line.

    The dashpot and cap terms use the half-step velocities the force used, so the ledger
    closes to first order in the step (``tests/engine/test_ledger.py`` measures it).
    """
    vcx, vcy, vcz, vn = contact_velocity(nx, ny, nz, lever_i, lever_j, dvx, dvy, dvz,
                                         wix, wiy, wiz, wjx, wjy, wjz)
    fn, load, kn_tangent, kt, gamma_t, x_max, d_max = normal_force(
        p, delta, r_eff, m_eff, 0.0, h_old[H_XMAX], h_old[H_DMAX], hertz, mepa, adhesive)
    fn_damped = normal_force(p, delta, r_eff, m_eff, -vn, h_old[H_XMAX], h_old[H_DMAX],
                             hertz, mepa, adhesive)[0]
    if p[FRICTION_LOAD] == LOAD_TOTAL:
        load = abs(fn_damped)
    damping = (fn_damped - fn) * (-vn) * dt  # γ_n v_n² dt
    plastic = 0.0
    if mepa is not None:
        n = p[N_EXP]
        k2 = p[K2]
        x_p_new = plastic_overlap(p, x_max, r_eff)
        elastic = mepa_stored_energy(k2, n, delta, x_p_new)
        if x_max != h_old[H_XMAX]:
            # the history moved (virgin loading, adhesive branch): plastic work = the
            # trapezoid work of the elastic-plastic force over the last drift (the overlap
            # changed by -v_n dt) minus the change of stored energy; the old point lies on
            # the old k2 line, since the history always passes through it
            d_old = delta + vn * dt
            if d_old < 0.0:
                d_old = 0.0
            x_p_old = plastic_overlap(p, h_old[H_XMAX], r_eff)
            f_old = 0.0
            e_old = 0.0
            if h_old[H_XMAX] > 0.0:
                f_old = k2 * (d_old ** n - x_p_old)
                e_old = mepa_stored_energy(k2, n, d_old, x_p_old)
            plastic = 0.5 * (f_old + fn) * (delta - d_old) - (elastic - e_old)
    elif hertz is not None:
        elastic = 0.4 * fn * delta
    else:
        elastic = 0.5 * fn * delta
    friction = 0.0
    stiffening = 0.0
    kn_old = kn_tangent
    kt_old = kt
    if tangential is not None or rolling is not None:
        d_prev = delta + vn * dt  # the overlap before the last drift
        if d_prev > 0.0 and (hertz is not None or (mepa is not None and h_old[H_DMAX] > 0.0)):
            old = normal_force(p, d_prev, r_eff, m_eff, 0.0, h_old[H_XMAX], h_old[H_DMAX],
                               hertz, mepa, adhesive)
            kn_old = old[2]
            kt_old = old[3]
    if tangential is not None and kt > 0.0:
        vtx = vcx - vn * nx
        vty = vcy - vn * ny
        vtz = vcz - vn * nz
        sx, sy, sz = _rotate_into_plane(h_old[H_SX], h_old[H_SY], h_old[H_SZ], nx, ny, nz)
        stiffening += 0.5 * (kt - kt_old) * (sx * sx + sy * sy + sz * sz)
        sx += vtx * dt
        sy += vty * dt
        sz += vtz * dt
        trial = kt * math.sqrt(sx * sx + sy * sy + sz * sz)
        cap = p[MU_S] * load
        if trial > cap:  # sliding: the capped force times the slip, |ξ_trial| - |ξ_capped|
            friction += cap * (trial - cap) / kt
        else:
            damping += gamma_t * (vtx * vtx + vty * vty + vtz * vtz) * dt
        elastic += 0.5 * kt * (h_new[H_SX] ** 2 + h_new[H_SY] ** 2 + h_new[H_SZ] ** 2)
    if rolling is not None:
        mu_r = p[MU_R]
        kr = 2.25 * kn_tangent * mu_r * mu_r * r_eff * r_eff
        if kr > 0.0:
            wrx = wix - wjx
            wry = wiy - wjy
            wrz = wiz - wjz
            wn = wrx * nx + wry * ny + wrz * nz
            wrx -= wn * nx
            wry -= wn * ny
            wrz -= wn * nz
            mx, my, mz = _rotate_into_plane(h_old[H_MX], h_old[H_MY], h_old[H_MZ], nx, ny, nz)
            kr_old = 2.25 * kn_old * mu_r * mu_r * r_eff * r_eff
            if kr_old > 0.0:
                stiffening += 0.5 * (mx * mx + my * my + mz * mz) * (1.0 / kr - 1.0 / kr_old)
            mx -= kr * wrx * dt
            my -= kr * wry * dt
            mz -= kr * wrz * dt
            trial = math.sqrt(mx * mx + my * my + mz * mz)
            cap = mu_r * r_eff * load
            if trial > cap:  # rolling at the cap: the capped torque times the plastic rotation
                friction += cap * (trial - cap) / kr
            elif p[ETA_R] > 0.0 and inv_rolling_inertia > 0.0:
                c_r = p[ETA_R] * 2.0 * math.sqrt(kr / inv_rolling_inertia)
                damping += c_r * (wrx * wrx + wry * wry + wrz * wrz) * dt
            elastic += 0.5 * (h_new[H_MX] ** 2 + h_new[H_MY] ** 2 + h_new[H_MZ] ** 2) / kr
    return elastic, damping, friction, plastic, stiffening


@kernel
def load_history(hist, k, tangential, rolling, mepa):
    """The history of contact ``k`` as a tuple (zeros in the slots a scene does not use).

    Only the slots of the compiled laws are stored; ``hist`` has ``history_columns`` columns.
    """
    sx = sy = sz = mx = my = mz = x_max = d_max = 0.0
    c = 0
    if tangential is not None:
        sx = hist[k, 0]
        sy = hist[k, 1]
        sz = hist[k, 2]
        c = 3
    if rolling is not None:
        mx = hist[k, c]
        my = hist[k, c + 1]
        mz = hist[k, c + 2]
        c += 3
    if mepa is not None:
        x_max = hist[k, c]
        d_max = hist[k, c + 1]
    return (sx, sy, sz, mx, my, mz, x_max, d_max)


@kernel
def store_history(hist, k, h, tangential, rolling, mepa):
    """Store the history tuple ``h`` of contact ``k`` (the inverse of :func:`load_history`)."""
    c = 0
    if tangential is not None:
        hist[k, 0] = h[H_SX]
        hist[k, 1] = h[H_SY]
        hist[k, 2] = h[H_SZ]
        c = 3
    if rolling is not None:
        hist[k, c] = h[H_MX]
        hist[k, c + 1] = h[H_MY]
        hist[k, c + 2] = h[H_MZ]
        c += 3
    if mepa is not None:
        hist[k, c] = h[H_XMAX]
        hist[k, c + 1] = h[H_DMAX]


def history_columns(tangential: bool, rolling: bool, mepa: bool) -> int:
    """Columns a scene's history array needs (at least 1)."""
    return max(1, 3 * tangential + 3 * rolling + 2 * mepa)


# ---- Python side: validated law parameters ---------------------------------------------
def damping_factor(restitution: float, n: float) -> float:
    """``α`` of ``γ_n = α sqrt(m* k δ^(n-1))`` that gives restitution ``e`` for ``f = k δ^n``.

    ``α = sqrt(2 (n + 1)) (-ln e) / sqrt(π² + ln² e)`` (REFERENCES §1.7): n = 1 is the linear
    spring-dashpot formula ``γ = 2 sqrt(m* k) (-ln e)/sqrt(π² + ln² e)``; n = 3/2 is EDEM's and
    LIGGGHTS' ``2 sqrt(5/6) β sqrt(S_n m*)``. Exact at any speed for the elastic power law.
    """
    if restitution >= 1.0:
        return 0.0
    log_e = math.log(restitution)
    return math.sqrt(2.0 * (n + 1.0)) * (-log_e) / math.sqrt(math.pi**2 + log_e**2)


def tangential_damping_factor(restitution: float, n: float) -> float:
    """``α_t`` of ``γ_t = α_t sqrt(m* k_t)``, with ``k_t`` the tangential tangent stiffness.

    ``α_t = sqrt(2 (n + 1)/n) (-ln e)/sqrt(π² + ln² e)``: the normal-damping ratio applied to
    the tangential spring, which for n = 3/2 is LIGGGHTS' ``2 sqrt(5/6) β sqrt(S_t m*)``
    (``normal_model_hertz.h``/``tangential_model_history.h``) and for n = 1 ``2 β sqrt(m* k_t)``.
    """
    return damping_factor(restitution, n) / math.sqrt(n)


@dataclass(frozen=True)
class ContactLaw:
    """The contact law of one interaction class (particle-particle, or particle-wall).

    ``normal`` is ``'linear'``, ``'hertz'`` or ``'mepa'``. SI units throughout.

    * linear: ``kn`` (N/m); tangential ``kt`` (N/m, default ``kappa_t * kn``).
    * hertz: either ``k_hertz`` (N/m^1.5, ``f = k δ^1.5``; tangential ``kappa_t * 1.5 k sqrt(δ)``)
      or the material form from ``youngs_modulus``/``poisson_ratio`` (E* and G* of two bodies
      of this material, or of this material against a wall with ``wall_youngs_modulus`` and
      ``wall_poisson_ratio``; Mindlin tangential stiffness ``8 G* sqrt(R* δ)``).
    * mepa: ``k1``, ``k2``, ``k_adh`` (N/m^n), ``n`` (>= 1); ``kappa_t`` gives
      ``k_t = κ n k1 δmax^(n-1)`` (κ = 1 is the seed's ``k_t = k1``); ``plastic_limit``
      φf (0, the default, is the seed's law): Luding's cap ``δp <= φf 2R*`` on the plastic
      overlap (:func:`plastic_overlap`).
    * all: ``restitution`` (0 < e <= 1; e = 1 is undamped), ``mu_s`` (sliding friction),
      ``mu_r`` (rolling friction), ``rolling_damping`` (η_r of the type C dashpot);
      ``friction_load``: the load N of the Coulomb and rolling caps: ``'elastic'`` (choice 5,
      the default: ``max(0, f_hys + k_adh δ^n)``, Luding's), ``'hysteretic'`` (the seed's
      eq. (6), ``f_t <= μs f_hys``: ``max(0, f_hys)``, so a contact in tension has no
      friction; the same as ``'elastic'`` without adhesion) or ``'total'`` (``|fn|`` with
      damping and tension, as LIGGGHTS and Yade do; for comparisons with those codes).
    """

    normal: str
    kn: float | None = None
    kt: float | None = None
    k_hertz: float | None = None
    youngs_modulus: float | None = None
    poisson_ratio: float | None = None
    wall_youngs_modulus: float | None = None
    wall_poisson_ratio: float | None = None
    k1: float | None = None
    k2: float | None = None
    k_adh: float = 0.0
    n: float | None = None
    kappa_t: float = 1.0
    restitution: float = 1.0
    mu_s: float = 0.0
    mu_r: float = 0.0
    rolling_damping: float = 0.0
    friction_load: str = "elastic"
    plastic_limit: float = 0.0
    source: str = field(default="contact law", compare=False)

    def __post_init__(self) -> None:
        self.validate()

    def with_(self, **changes) -> "ContactLaw":
        """A copy with some parameters changed (e.g. a wall's friction)."""
        return replace(self, **changes)

    # -- validation -------------------------------------------------------------------
    def _fail(self, name: str, value, allowed: str) -> None:
        raise InputError(f"{self.source}: {name} = {value!r}: allowed {allowed}")

    def _positive(self, name: str) -> None:
        value = getattr(self, name)
        if value is None or not np.isfinite(value) or value <= 0.0:
            self._fail(name, value, "a finite number > 0")

    def validate(self) -> None:
        if self.normal not in NORMAL_LAWS:
            self._fail("normal", self.normal, "one of " + ", ".join(NORMAL_LAWS))
        if self.normal == "linear":
            self._positive("kn")
            if self.kt is not None and not (np.isfinite(self.kt) and self.kt >= 0.0):
                self._fail("kt", self.kt, "a finite number >= 0")
        elif self.normal == "hertz":
            if self.k_hertz is None:
                self._positive("youngs_modulus")
                if self.poisson_ratio is None or not (-1.0 < self.poisson_ratio < 0.5):
                    self._fail("poisson_ratio", self.poisson_ratio, "-1 < nu < 0.5")
            else:
                self._positive("k_hertz")
        else:
            self._positive("k1")
            self._positive("k2")
            if self.k2 < self.k1:
                self._fail("k2", self.k2, f">= k1 = {self.k1!r} (unloading is stiffer than loading)")
            if self.n is None or not (np.isfinite(self.n) and self.n >= 1.0):
                self._fail("n", self.n, "a number >= 1")
            if not (np.isfinite(self.k_adh) and self.k_adh >= 0.0):
                self._fail("k_adh", self.k_adh, "a finite number >= 0")
            if not (np.isfinite(self.plastic_limit) and 0.0 <= self.plastic_limit < 1.0):
                self._fail("plastic_limit", self.plastic_limit, "0 <= phi_f < 1 (0: no limit)")
        if not (0.0 < self.restitution <= 1.0):
            self._fail("restitution", self.restitution, "0 < e <= 1")
        if self.friction_load not in FRICTION_LOADS:
            self._fail("friction_load", self.friction_load, "one of " + ", ".join(map(repr, FRICTION_LOADS)))
        for name in ("mu_s", "mu_r", "rolling_damping", "kappa_t"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                self._fail(name, value, "a finite number >= 0")

    # -- derived ------------------------------------------------------------------------
    @property
    def exponent(self) -> float:
        """The exponent n of ``f = k δ^n``."""
        return {"linear": 1.0, "hertz": 1.5}.get(self.normal, self.n)

    def effective_moduli(self) -> tuple[float, float]:
        """``(E*, G*)`` of the Hertz material form (0, 0 otherwise).

        ``1/E* = (1-ν1²)/E1 + (1-ν2²)/E2`` and ``1/G* = 2(2-ν1)(1+ν1)/E1 + 2(2-ν2)(1+ν2)/E2``
        (LIGGGHTS/EDEM). The second body is a particle of the same material unless wall
        moduli are given.
        """
        if self.normal != "hertz" or self.k_hertz is not None:
            return 0.0, 0.0
        e1, v1 = self.youngs_modulus, self.poisson_ratio
        e2 = self.wall_youngs_modulus if self.wall_youngs_modulus is not None else e1
        v2 = self.wall_poisson_ratio if self.wall_poisson_ratio is not None else v1
        e_star = 1.0 / ((1 - v1**2) / e1 + (1 - v2**2) / e2)
        g_star = 1.0 / (2 * (2 - v1) * (1 + v1) / e1 + 2 * (2 - v2) * (1 + v2) / e2)
        return e_star, g_star

    def row(self) -> np.ndarray:
        """The parameter row the kernels read (slots named in this module)."""
        p = np.zeros(N_SLOTS)
        n = self.exponent
        p[MU_S] = self.mu_s
        p[MU_R] = self.mu_r
        p[ETA_R] = self.rolling_damping
        p[ALPHA_N] = damping_factor(self.restitution, n)
        p[ALPHA_T] = tangential_damping_factor(self.restitution, n)
        p[N_EXP] = n
        p[KAPPA_T] = self.kappa_t
        p[FRICTION_LOAD] = FRICTION_LOADS[self.friction_load]
        if self.normal == "linear":
            p[K_N] = self.kn
            p[K_T] = self.kt if self.kt is not None else self.kappa_t * self.kn
        elif self.normal == "hertz":
            if self.k_hertz is None:  # material form, s = sqrt(R* delta)
                e_star, g_star = self.effective_moduli()
                p[HZ_RADIUS] = 1.0
                p[HZ_KN] = 4.0 / 3.0 * e_star
                p[HZ_KT] = 8.0 * g_star
            else:  # coefficient form, s = sqrt(delta)
                p[HZ_KN] = self.k_hertz
                p[HZ_KT] = self.kappa_t * 1.5 * self.k_hertz
            p[HZ_GN] = p[ALPHA_N] * math.sqrt(p[HZ_KN])
            p[HZ_GT] = p[ALPHA_T] * math.sqrt(p[HZ_KT])
        else:
            p[K1] = self.k1
            p[K2] = self.k2
            p[K_ADH] = self.k_adh
            p[PLASTIC_LIMIT] = self.plastic_limit
        return p

    def force_at(self, delta: float, r_eff: float) -> float:
        """Elastic (virgin-loading) normal force at overlap ``delta`` (N)."""
        return self.stiffness_coefficient(r_eff) * delta**self.exponent

    def stiffness_coefficient(self, r_eff: float) -> float:
        """``k`` of ``f = k δ^n`` on virgin loading (``k1`` for MEPA)."""
        if self.normal == "linear":
            return self.kn
        if self.normal == "hertz":
            if self.k_hertz is not None:
                return self.k_hertz
            return 4.0 / 3.0 * self.effective_moduli()[0] * math.sqrt(r_eff)
        return self.k1

    def overlap_at(self, force: float, r_eff: float) -> float:
        """Overlap reached on virgin loading under a normal ``force`` (m)."""
        return (max(force, 0.0) / self.stiffness_coefficient(r_eff)) ** (1.0 / self.exponent)

    def max_stiffness(self, delta_max: float, r_eff: float) -> float:
        """The stiffest branch a contact that reached ``delta_max`` can use (N/m).

        The larger of the normal tangent stiffness (for MEPA the unloading branch
        ``n k2 δmax^(n-1)``) and ``3.5 k_t``: a tangential spring coupled to rotation acts
        on ``2/7 m*`` (REFERENCES §3).
        """
        n = self.exponent
        d = max(delta_max, 0.0)
        if self.normal == "linear":
            kn = self.kn
            kt = self.kt if self.kt is not None else self.kappa_t * self.kn
        elif self.normal == "hertz":
            kn = 1.5 * self.stiffness_coefficient(r_eff) * math.sqrt(d)
            if self.k_hertz is not None:
                kt = self.kappa_t * kn
            else:
                kt = 8.0 * self.effective_moduli()[1] * math.sqrt(r_eff * d)
        else:
            kn = n * self.k2 * d ** (n - 1.0)
            kt = self.kappa_t * n * self.k1 * d ** (n - 1.0)
        if self.mu_s == 0.0:
            kt = 0.0
        return max(kn, 3.5 * kt)
