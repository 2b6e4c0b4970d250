"""The compiled time loop: ``advance_kernel`` runs many steps without returning to Python.

One step (leapfrog, equivalent to velocity Verlet; positions at whole steps, velocities at
half steps):

0. the servo walls' velocities from the previous step's measured force;
1. pair forces at ``x(t)`` with the half-step velocities (in a sector periodic in the angle,
   a pair across a seam meets the partner's image turned by ±Θ), each chunk of particles writing
   into its own window of the force buffer (race-free; the windows are summed in a fixed
   order, so a run depends on the thread count only through round-off). Each thread owns a
   contiguous run of chunks and takes them in order, then takes what is left of the others'
   (``take_chunk``, counters advanced by ``jit.fetch_add``): a thread keeps its particles in
   its core's cache from step to step, and one slowed down by the host or by a denser part
   of the bed leaves chunks to the others, while the result does not depend on which thread
   took which chunk;
2. per particle (the same chunks, taken the same way, in the same parallel region: a
   chunk starts as soon as the pair chunks that reach its particles are done): sum the
   windows that hold the particle, add wall contacts and gravity, kick ``v += F/m dt``,
   drift ``x += v dt``; kinematic particles (bars, roughness) follow their wall rigidly;
3. walls move with their velocity.

Each particle is tested only against the walls of its list (``wall_start``/``wall_partner``,
built at each rebuild by :mod:`shearlab.engine.wall_list`), whose slots also hold the
particle-wall contact history.

The kernel returns early when a particle has moved more than half the skin (the caller
rebuilds the neighbour list and calls again) or when a guard trips (NaN/inf or a speed
blow-up, an overlap beyond the allowed fraction of the radius). Samples (wall force and
torque averaged over each interval, wall position, kinetic energy, largest overlap,
number of contacts) are accumulated inside the kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from shearlab.engine.jit import fetch_add, kernel, serial_twin

from shearlab.engine.laws import (contact_energy, contact_response, contact_response_inline, load_history,
                                  param_tuple, store_history)

# wall kinds
PLANE = 0
CYLINDER_INSIDE = 1  # particles inside the cylinder (outer wall of an annulus)
CYLINDER_OUTSIDE = 2  # particles outside the cylinder (inner wall of an annulus)
TRIANGLE = 3  # a two-sided triangle (plates, meshes; see walls)
MAX_TRIANGLE_GROUPS = 63  # groups are bits of one int64 per particle
# where on a triangle the closest point lies
ON_FACE = 0
ON_EDGE = 1
ON_VERTEX = 2

# kernel status
DONE = 0
REBUILD = 1
GUARD_OVERLAP = 2
GUARD_SPEED = 3

# columns of the per-sample wall record
W_FX, W_FY, W_FZ, W_TORQUE, W_OX, W_OY, W_OZ, W_ANGLE = range(8)
N_WALL_COLUMNS = 8
# columns of the per-sample scalar record (the ledger's only in ledger scenes)
(S_KINETIC, S_MAX_OVERLAP, S_CONTACTS, S_MAX_SPEED, S_WALL_WORK, S_GRAVITY_WORK, S_ELASTIC,
 S_DAMPING, S_FRICTION, S_PLASTIC, S_STIFFENING) = range(11)
N_SCALAR_COLUMNS = 11
# the energy ledger's running sums (J, since the scene was built): work of the walls on the
# particles, work of gravity, dissipation in dashpots, at the friction caps, by plastic flow,
# and the energy springs gain when their stiffness rises (laws.contact_energy)
E_WALL, E_GRAVITY, E_DAMPING, E_FRICTION, E_PLASTIC, E_STIFFENING = range(6)
N_LEDGER = 6
# columns of the per-chunk statistics
(C_MAX_RATIO, C_CONTACTS, C_MAX_DISP, C_MAX_SPEED, C_KINETIC, C_ELASTIC, C_DAMPING, C_FRICTION,
 C_PLASTIC, C_GRAVITY, C_STIFFENING) = range(11)
N_CHUNK_STATS = 11
# columns of a chunk's force-buffer window: one past the last particle its pairs reach, and
# the buffer row particle i of the window would have at i = 0 (the window's first row minus
# the chunk's first particle), so that particle i's row is ``row0 + i``
WINDOW_REACH, WINDOW_ROW0 = range(2)
# the chunk counter array, one cache line (8 entries) per counter: worker w's next pair chunk
# at 8 w, its next per-particle chunk at 8 (chunks + w), and chunk c's "pairs done" flag at
# 8 (2 chunks + c) (there are at most as many workers as chunks)


def chunk_counter_size(chunks: int) -> int:
    """Entries of the chunk counter array for ``chunks`` chunks (see above)."""
    return 8 * 3 * chunks


@kernel
def take_chunk(chunk_counter, base, worker, workers, n_chunks):
    """The next chunk for ``worker``, or -1 when every chunk is taken.

    Each worker owns a contiguous run of chunks (``worker * n_chunks // workers`` on) and
    takes from it first, in order; when it is done it takes from the others' runs in turn
    (a worker slowed down by the host leaves its last chunks to the others). Owning the same
    particles every step keeps them in that core's cache: with one shared counter the chunks
    went to the threads in the order they came free, so each step most of a chunk's
    particles and its force window had last been written by the other core. The counters
    are ``chunk_counter[base + 8 v]``, one per worker v."""
    for d in range(workers):
        v = worker + d
        if v >= workers:
            v -= workers
        lo = v * n_chunks // workers
        hi = (v + 1) * n_chunks // workers
        c = lo + fetch_add(chunk_counter, base + 8 * v, 1)
        if c < hi:
            return c
    return -1

# wall servo columns: active (0/1), target compressive force (N), gain (m/s/N), max speed
# (m/s), integral time (s; 0 = proportional only), integral of the force error (N s),
# filter time of the measured force (s; 0 = unfiltered), the filtered force (N)
(SERVO_ACTIVE, SERVO_TARGET, SERVO_GAIN, SERVO_VMAX, SERVO_TI, SERVO_INTEGRAL, SERVO_TF,
 SERVO_FILTERED) = range(8)


@kernel
def _rotate(ax, ay, az, c, s, vx, vy, vz):
    """Rotate ``v`` about the unit axis ``a`` by the angle with cosine c and sine s."""
    dot = ax * vx + ay * vy + az * vz
    cx = ay * vz - az * vy
    cy = az * vx - ax * vz
    cz = ax * vy - ay * vx
    return (vx * c + cx * s + ax * dot * (1.0 - c),
            vy * c + cy * s + ay * dot * (1.0 - c),
            vz * c + cz * s + az * dot * (1.0 - c))


@kernel
def closest_on_triangle(px, py, pz, bx, by, bz, cx, cy, cz):
    """The point of the triangle (0, b, c) closest to p, and where it lies (``ON_FACE``,
    ``ON_EDGE``, ``ON_VERTEX``): Ericson (2005) §5.1.5, by Voronoi regions. All relative to
    the vertex a."""
    d1 = bx * px + by * py + bz * pz
    d2 = cx * px + cy * py + cz * pz
    if d1 <= 0.0 and d2 <= 0.0:
        return 0.0, 0.0, 0.0, ON_VERTEX
    qx = px - bx
    qy = py - by
    qz = pz - bz
    d3 = bx * qx + by * qy + bz * qz
    d4 = cx * qx + cy * qy + cz * qz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, ON_VERTEX
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return v * bx, v * by, v * bz, ON_EDGE
    qx = px - cx
    qy = py - cy
    qz = pz - cz
    d5 = bx * qx + by * qy + bz * qz
    d6 = cx * qx + cy * qy + cz * qz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, ON_VERTEX
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return w * cx, w * cy, w * cz, ON_EDGE
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), ON_EDGE
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return v * bx + w * cx, v * by + w * cy, v * bz + w * cz, ON_FACE


@kernel
def triangle_distances(pos, a, b, c):
    """Distance of each point of ``pos`` to the triangle with vertices a, b, c."""
    out = np.empty(pos.shape[0])
    for i in range(pos.shape[0]):
        px = pos[i, 0] - a[0]
        py = pos[i, 1] - a[1]
        pz = pos[i, 2] - a[2]
        qx, qy, qz, _ = closest_on_triangle(px, py, pz, b[0] - a[0], b[1] - a[1], b[2] - a[2],
                                            c[0] - a[0], c[1] - a[1], c[2] - a[2])
        out[i] = math.sqrt((px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2)
    return out


@kernel
def pair_chunk(c, pos, vel, omega, radius, inv_mass, inv_rolling, row_of, start, partner, shift,
               hist, in_contact, params, dt, periodic_length, sector_cs, chunk_bounds, chunk_window,
               force_buffer, chunk_stats, scratch, scratch_index,
               hertz, mepa, adhesive, tangential, rolling, periodic, sector, ledger):
    """Pair forces of chunk ``c``'s particles (step 1 of :func:`advance_kernel`).

    Each pair is visited once, from its lower-numbered particle; the force on the partner
    goes into this chunk's own window of ``force_buffer`` (rows ``chunk_window[c]``; only
    chunk ``c`` writes them: race-free). A function of its own,
    outside the parallel loop, so that the contact law can be inlined into it:
    ``contact_response_inline`` (Numba cannot inline into a ``prange`` body). Called once
    per chunk and step, the call costs nothing; the inlined law saves passing its parameter
    row and history through memory for every contact (+24-28 % particle-steps/s on the
    peer bed, measured against the out-of-line call in one process).

    In a sector (``sector`` not None) a pair with ``shift[k, 0] = s`` ≠ 0 meets j's image
    ``R(s Θ)``: j's position, velocity and spin are turned into i's frame and j's force and
    torque back into its own (``sector_cs`` = cos Θ, sin Θ; s is ±1).
    """
    max_ratio = 0.0
    contacts = 0
    e_elastic = 0.0
    e_damping = 0.0
    e_friction = 0.0
    e_plastic = 0.0
    e_stiffening = 0.0
    p_bulk = param_tuple(params, 0)
    row0 = chunk_window[c, WINDOW_ROW0]
    for i in range(chunk_bounds[c], chunk_bounds[c + 1]):
        xi = pos[i, 0]
        yi = pos[i, 1]
        zi = pos[i, 2]
        ri = radius[i]
        imi = inv_mass[i]
        fix = 0.0
        fiy = 0.0
        fiz = 0.0
        tix = 0.0
        tiy = 0.0
        tiz = 0.0
        # pass 1: which partners touch (no data-dependent branch: the compiled
        # loop does not mispredict on the contact test), forget ended contacts
        n_touch = 0
        for k in range(start[i], start[i + 1]):
            j = partner[k]
            dx = xi - pos[j, 0]
            dy = yi - pos[j, 1]
            dz = zi - pos[j, 2]
            if sector is not None and shift[k, 0] != 0:
                sin_s = shift[k, 0] * sector_cs[1]
                dx = xi - (sector_cs[0] * pos[j, 0] - sin_s * pos[j, 1])
                dy = yi - (sin_s * pos[j, 0] + sector_cs[0] * pos[j, 1])
            if periodic is not None:
                dx -= shift[k, 0] * periodic_length[0]
                dy -= shift[k, 1] * periodic_length[1]
                dz -= shift[k, 2] * periodic_length[2]
            rsum = ri + radius[j]
            d2 = dx * dx + dy * dy + dz * dz
            touching = d2 < rsum * rsum
            scratch_index[c, n_touch] = k
            scratch[c, n_touch, 0] = dx
            scratch[c, n_touch, 1] = dy
            scratch[c, n_touch, 2] = dz
            scratch[c, n_touch, 3] = d2
            n_touch += touching
            if in_contact[k] and not touching:  # choice 4: the contact ended
                in_contact[k] = 0
                for h in range(hist.shape[1]):
                    hist[k, h] = 0.0
        contacts += n_touch
        # pass 2: the contacts
        for a in range(n_touch):
            k = scratch_index[c, a]
            j = partner[k]
            dx = scratch[c, a, 0]
            dy = scratch[c, a, 1]
            dz = scratch[c, a, 2]
            rj = radius[j]
            rsum = ri + rj
            dist = math.sqrt(scratch[c, a, 3])
            delta = rsum - dist
            imj = inv_mass[j]
            im_sum = imi + imj
            # one division for the three reciprocals 1/dist, 1/rsum, 1/(imi + imj)
            inv_all = 1.0 / (dist * rsum * im_sum)
            inv_d = rsum * im_sum * inv_all
            nx = dx * inv_d
            ny = dy * inv_d
            nz = dz * inv_d
            in_contact[k] = 1
            r_eff = ri * rj * dist * im_sum * inv_all
            m_eff = dist * rsum * inv_all
            inv_ir = 0.0
            if rolling is not None:
                inv_ir = inv_rolling[i] + inv_rolling[j]
            r_small = ri if ri < rj else rj
            if delta > max_ratio * r_small:
                max_ratio = delta / r_small
            p = p_bulk
            if row_of[i] != 0 or row_of[j] != 0:
                p = param_tuple(params, row_of[i] if row_of[i] > row_of[j] else row_of[j])
            h_old = load_history(hist, k, tangential, rolling, mepa)
            vjx = vel[j, 0]
            vjy = vel[j, 1]
            wjx = omega[j, 0]
            wjy = omega[j, 1]
            cos_s = 1.0
            sin_s = 0.0
            if sector is not None and shift[k, 0] != 0:  # j's image: its motion in i's frame
                cos_s = sector_cs[0]
                sin_s = shift[k, 0] * sector_cs[1]
                vjx = cos_s * vel[j, 0] - sin_s * vel[j, 1]
                vjy = sin_s * vel[j, 0] + cos_s * vel[j, 1]
                wjx = cos_s * omega[j, 0] - sin_s * omega[j, 1]
                wjy = sin_s * omega[j, 0] + cos_s * omega[j, 1]
            fx, fy, fz, ax, ay, az, bx, by, bz, fn, h = contact_response_inline(
                p, delta, nx, ny, nz, r_eff, m_eff, inv_ir,
                ri - 0.5 * delta, rj - 0.5 * delta,
                vel[i, 0] - vjx, vel[i, 1] - vjy, vel[i, 2] - vel[j, 2],
                omega[i, 0], omega[i, 1], omega[i, 2],
                wjx, wjy, omega[j, 2],
                dt, h_old, hertz, mepa, adhesive, tangential, rolling)
            store_history(hist, k, h, tangential, rolling, mepa)
            if ledger is not None:
                el, dm, fr, pl, st = contact_energy(
                    p, delta, nx, ny, nz, r_eff, m_eff, inv_ir,
                    ri - 0.5 * delta, rj - 0.5 * delta,
                    vel[i, 0] - vjx, vel[i, 1] - vjy, vel[i, 2] - vel[j, 2],
                    omega[i, 0], omega[i, 1], omega[i, 2],
                    wjx, wjy, omega[j, 2],
                    dt, h_old, h, hertz, mepa, adhesive, tangential, rolling)
                e_elastic += el
                e_damping += dm
                e_friction += fr
                e_plastic += pl
                e_stiffening += st
            fix += fx
            fiy += fy
            fiz += fz
            tix += ax
            tiy += ay
            tiz += az
            if sector is not None and shift[k, 0] != 0:  # back into j's own frame: R(-s Θ)
                fx, fy = cos_s * fx + sin_s * fy, cos_s * fy - sin_s * fx
                bx, by = cos_s * bx + sin_s * by, cos_s * by - sin_s * bx
            force_buffer[row0 + j, 0] -= fx
            force_buffer[row0 + j, 1] -= fy
            force_buffer[row0 + j, 2] -= fz
            force_buffer[row0 + j, 3] += bx
            force_buffer[row0 + j, 4] += by
            force_buffer[row0 + j, 5] += bz
        force_buffer[row0 + i, 0] += fix
        force_buffer[row0 + i, 1] += fiy
        force_buffer[row0 + i, 2] += fiz
        force_buffer[row0 + i, 3] += tix
        force_buffer[row0 + i, 4] += tiy
        force_buffer[row0 + i, 5] += tiz
    chunk_stats[c, C_MAX_RATIO] = max_ratio
    chunk_stats[c, C_CONTACTS] = contacts
    if ledger is not None:
        chunk_stats[c, C_ELASTIC] = e_elastic
        chunk_stats[c, C_DAMPING] = e_damping
        chunk_stats[c, C_FRICTION] = e_friction
        chunk_stats[c, C_PLASTIC] = e_plastic
        chunk_stats[c, C_STIFFENING] = e_stiffening


@kernel(parallel=True)
def advance_kernel(
    # particles
    pos, vel, omega, force, torque, radius, inv_mass, inv_inertia, inv_rolling, row_of,
    kin_group, body_ref, pos_ref,
    # neighbour list and contact history
    start, partner, shift, hist, in_contact, wall_hist, wall_in_contact, wall_start, wall_partner,
    # walls
    wall_kind, wall_origin, wall_normal, wall_radius, wall_vel, wall_axis, wall_omega,
    wall_angle, wall_row, wall_servo, wall_measured, wall_edges, wall_surface, wall_group,
    # laws and scene
    params, gravity, dt, periodic_length, sector_cs, half_skin_sq, max_overlap_ratio,
    max_speed_sq,
    # work arrays
    chunk_bounds, chunk_window, chunk_counter, workers, force_buffer, chunk_stats, wall_acc, scratch, scratch_index,
    # sampling
    n_steps, sample_every, step_in_call, sample_wall, sample_scalar, interval_acc,
    kick_first, energy,
    # compile-time selectors (None or not None)
    hertz, mepa, adhesive, tangential, rolling, cylinders, periodic, sector, ledger, triangles, surfaces,
):
    n_walls = wall_kind.shape[0]
    n_chunks = chunk_bounds.shape[0] - 1
    for step in range(n_steps):
        local_step = step_in_call + step + 1  # steps done in this advance call after this one
        is_sample = local_step % sample_every == 0
        kick = dt
        if step == 0 and kick_first != 1.0:
            kick = dt * kick_first
        # new wall states (used by the walls' contacts and the kinematic particles' positions
        # at t + dt in the per-particle pass; the pair forces do not read them): the servo
        # velocity from the previous step's measured force
        for w in range(n_walls):
            if wall_servo[w, SERVO_ACTIVE] > 0.0:
                nxw = wall_normal[w, 0]
                nyw = wall_normal[w, 1]
                nzw = wall_normal[w, 2]
                load = -(wall_measured[w, 0] * nxw + wall_measured[w, 1] * nyw
                         + wall_measured[w, 2] * nzw)
                t_f = wall_servo[w, SERVO_TF]
                if t_f > 0.0:  # low-pass: single contacts hitting the wall are noise here
                    load = wall_servo[w, SERVO_FILTERED] + (load - wall_servo[w, SERVO_FILTERED]) * (dt / (t_f + dt))
                    wall_servo[w, SERVO_FILTERED] = load
                error = wall_servo[w, SERVO_TARGET] - load
                integral = wall_servo[w, SERVO_INTEGRAL]
                t_i = wall_servo[w, SERVO_TI]
                v = wall_servo[w, SERVO_GAIN] * (error + (integral / t_i if t_i > 0.0 else 0.0))
                vmax = wall_servo[w, SERVO_VMAX]
                if v > vmax:
                    v = vmax
                elif v < -vmax:
                    v = -vmax
                else:  # integrate only while not saturated (anti-windup)
                    wall_servo[w, SERVO_INTEGRAL] = integral + error * dt
                wall_vel[w, 0] = v * nxw
                wall_vel[w, 1] = v * nyw
                wall_vel[w, 2] = v * nzw

        # ---- 1. pair forces, 2. per particle: one parallel region -----------------------
        # A chunk's per-particle pass waits only for the chunks whose pairs reach its
        # particles (its own and the few before it), not for all of them: a thread that
        # runs out of pair chunks goes on with the first per-particle chunks while the other
        # finishes its last pair chunk, and a step has one fork and join instead of two.
        part_base = 8 * n_chunks
        done_base = 16 * n_chunks
        for w in range(workers):
            chunk_counter[8 * w] = 0
            chunk_counter[part_base + 8 * w] = 0
        for c in range(n_chunks):
            chunk_counter[done_base + 8 * c] = 0
        for worker in prange(workers):
            while True:
                c = take_chunk(chunk_counter, 0, worker, workers, n_chunks)
                if c < 0:
                    break
                pair_chunk(c, pos, vel, omega, radius, inv_mass, inv_rolling, row_of, start, partner,
                           shift, hist, in_contact, params, dt, periodic_length, sector_cs,
                           chunk_bounds, chunk_window, force_buffer, chunk_stats, scratch, scratch_index,
                           hertz, mepa, adhesive, tangential, rolling, periodic, sector, ledger)
                fetch_add(chunk_counter, done_base + 8 * c, 1)  # release: its window is written
            # a worker gets here only when every pair chunk has been taken by a running worker,
            # and a pair chunk never waits: the waits below always end
            while True:
                c = take_chunk(chunk_counter, part_base, worker, workers, n_chunks)
                if c < 0:
                    break
                first = chunk_bounds[c]
                for b in range(c + 1):  # the chunks whose pairs read or write this chunk's particles
                    if chunk_window[b, WINDOW_REACH] > first:
                        while fetch_add(chunk_counter, done_base + 8 * b, 0) == 0:
                            pass
                max_ratio = chunk_stats[c, C_MAX_RATIO]
                contacts = chunk_stats[c, C_CONTACTS]
                max_disp_sq = 0.0
                max_v_sq = 0.0
                kinetic = 0.0
                # the wall contacts' ledger terms, added to the pair loop's at the end
                e_elastic = 0.0
                e_damping = 0.0
                e_friction = 0.0
                e_plastic = 0.0
                e_gravity = 0.0
                e_stiffening = 0.0
                for w in range(n_walls):
                    for q in range(4):
                        wall_acc[c, w, q] = 0.0
                for i in range(chunk_bounds[c], chunk_bounds[c + 1]):
                    fx = 0.0
                    fy = 0.0
                    fz = 0.0
                    tx = 0.0
                    ty = 0.0
                    tz = 0.0
                    for b in range(c + 1):  # the chunks whose pairs can reach particle i
                        if i < chunk_window[b, WINDOW_REACH]:
                            row = chunk_window[b, WINDOW_ROW0] + i
                            fx += force_buffer[row, 0]
                            fy += force_buffer[row, 1]
                            fz += force_buffer[row, 2]
                            tx += force_buffer[row, 3]
                            ty += force_buffer[row, 4]
                            tz += force_buffer[row, 5]
                            for q in range(6):
                                force_buffer[row, q] = 0.0
                    g = kin_group[i]
                    if g >= 0:
                        # kinematic particle: its contact force acts on wall g
                        ox = wall_origin[g, 0]
                        oy = wall_origin[g, 1]
                        oz = wall_origin[g, 2]
                        rx = pos[i, 0] - ox
                        ry = pos[i, 1] - oy
                        rz = pos[i, 2] - oz
                        ax = wall_axis[g, 0]
                        ay = wall_axis[g, 1]
                        az = wall_axis[g, 2]
                        wall_acc[c, g, 0] += fx
                        wall_acc[c, g, 1] += fy
                        wall_acc[c, g, 2] += fz
                        wall_acc[c, g, 3] += (ax * (ry * fz - rz * fy) + ay * (rz * fx - rx * fz)
                                              + az * (rx * fy - ry * fx) + ax * tx + ay * ty + az * tz)
                        force[i, 0] = fx
                        force[i, 1] = fy
                        force[i, 2] = fz
                        torque[i, 0] = tx
                        torque[i, 1] = ty
                        torque[i, 2] = tz
                        # rigid motion to t + dt
                        ang = wall_angle[g] + wall_omega[g] * dt
                        px, py, pz = _rotate(ax, ay, az, math.cos(ang), math.sin(ang),
                                             body_ref[i, 0], body_ref[i, 1], body_ref[i, 2])
                        nox = ox + wall_vel[g, 0] * dt
                        noy = oy + wall_vel[g, 1] * dt
                        noz = oz + wall_vel[g, 2] * dt
                        pos[i, 0] = nox + px
                        pos[i, 1] = noy + py
                        pos[i, 2] = noz + pz
                        om = wall_omega[g]
                        omega[i, 0] = om * ax
                        omega[i, 1] = om * ay
                        omega[i, 2] = om * az
                        vel[i, 0] = wall_vel[g, 0] + om * (ay * pz - az * py)
                        vel[i, 1] = wall_vel[g, 1] + om * (az * px - ax * pz)
                        vel[i, 2] = wall_vel[g, 2] + om * (ax * py - ay * px)
                        ddx = pos[i, 0] - pos_ref[i, 0]
                        ddy = pos[i, 1] - pos_ref[i, 1]
                        ddz = pos[i, 2] - pos_ref[i, 2]
                        dsq = ddx * ddx + ddy * ddy + ddz * ddz
                        if dsq > max_disp_sq:
                            max_disp_sq = dsq
                        continue
                    ri = radius[i]
                    imi = inv_mass[i]
                    xi = pos[i, 0]
                    yi = pos[i, 1]
                    zi = pos[i, 2]
                    face_groups = 0  # bit g: the particle touches a face of triangle group g
                    n_points = 0  # edge and vertex contacts counted so far (in scratch[c])
                    # a contact passing from one triangle of a group to the next this step (a
                    # seam of a plate or mesh) keeps its history: the triangle contacts that
                    # ended and began, counted, the first ended one's history kept until the end
                    ended_slot = -1
                    ended_group = -1
                    n_ended = 0
                    started_slot = -1
                    started_group = -1
                    n_started = 0
                    if triangles is not None:
                        for kw in range(wall_start[i], wall_start[i + 1]):
                            w = wall_partner[kw]
                            if wall_kind[w] == TRIANGLE:
                                rx = xi - wall_origin[w, 0]
                                ry = yi - wall_origin[w, 1]
                                rz = zi - wall_origin[w, 2]
                                if abs(rx * wall_normal[w, 0] + ry * wall_normal[w, 1] + rz * wall_normal[w, 2]) >= ri:
                                    continue  # farther from its plane than a radius: no contact
                                qx, qy, qz, where = closest_on_triangle(
                                    rx, ry, rz, wall_edges[w, 0, 0], wall_edges[w, 0, 1], wall_edges[w, 0, 2],
                                    wall_edges[w, 1, 0], wall_edges[w, 1, 1], wall_edges[w, 1, 2])
                                if where == ON_FACE:
                                    d2w = (rx - qx) ** 2 + (ry - qy) ** 2 + (rz - qz) ** 2
                                    if d2w < ri * ri:
                                        face_groups |= 1 << wall_group[w]
                    for kw in range(wall_start[i], wall_start[i + 1]):  # this particle's walls (wall_list)
                        w = wall_partner[kw]
                        kind = wall_kind[w]
                        ox = wall_origin[w, 0]
                        oy = wall_origin[w, 1]
                        oz = wall_origin[w, 2]
                        rx = xi - ox
                        ry = yi - oy
                        rz = zi - oz
                        ex = wall_normal[w, 0]
                        ey = wall_normal[w, 1]
                        ez = wall_normal[w, 2]
                        delta = -1.0
                        nx = 0.0
                        ny = 0.0
                        nz = 0.0
                        if kind == PLANE:
                            dist = rx * ex + ry * ey + rz * ez
                            delta = ri - dist
                            nx = ex
                            ny = ey
                            nz = ez
                        elif triangles is not None and kind == TRIANGLE and abs(rx * ex + ry * ey + rz * ez) < ri:
                            qx, qy, qz, where = closest_on_triangle(
                                rx, ry, rz, wall_edges[w, 0, 0], wall_edges[w, 0, 1], wall_edges[w, 0, 2],
                                wall_edges[w, 1, 0], wall_edges[w, 1, 1], wall_edges[w, 1, 2])
                            gx = rx - qx
                            gy = ry - qy
                            gz = rz - qz
                            dist = math.sqrt(gx * gx + gy * gy + gz * gz)
                            if 0.0 < dist < ri:
                                count = True
                                if where != ON_FACE:
                                    group = wall_group[w]
                                    if (face_groups >> group) & 1:
                                        count = False  # a face of this group carries the contact
                                    else:
                                        # the same edge or vertex seen from another triangle?
                                        px_ = ox + qx
                                        py_ = oy + qy
                                        pz_ = oz + qz
                                        tol = 1e-6 * ri
                                        for a in range(n_points):
                                            if (scratch[c, a, 3] == group and abs(scratch[c, a, 0] - px_) < tol
                                                    and abs(scratch[c, a, 1] - py_) < tol
                                                    and abs(scratch[c, a, 2] - pz_) < tol):
                                                count = False
                                                break
                                        if count and n_points < scratch.shape[1]:
                                            scratch[c, n_points, 0] = px_
                                            scratch[c, n_points, 1] = py_
                                            scratch[c, n_points, 2] = pz_
                                            scratch[c, n_points, 3] = group
                                            n_points += 1
                                if count:
                                    delta = ri - dist
                                    nx = gx / dist
                                    ny = gy / dist
                                    nz = gz / dist
                        elif cylinders is not None:
                            t = rx * ex + ry * ey + rz * ez
                            qx = rx - t * ex
                            qy = ry - t * ey
                            qz = rz - t * ez
                            rr = math.sqrt(qx * qx + qy * qy + qz * qz)
                            if rr > 0.0:
                                if kind == CYLINDER_INSIDE:
                                    delta = rr + ri - wall_radius[w]
                                    nx = -qx / rr
                                    ny = -qy / rr
                                    nz = -qz / rr
                                else:
                                    delta = wall_radius[w] + ri - rr
                                    nx = qx / rr
                                    ny = qy / rr
                                    nz = qz / rr
                        if delta <= 0.0:
                            if wall_in_contact[kw]:
                                wall_in_contact[kw] = 0
                                if triangles is not None and kind == TRIANGLE:
                                    n_ended += 1
                                    if ended_slot < 0:  # cleared below, or handed to its successor
                                        ended_slot = kw
                                        ended_group = wall_group[w]
                                        continue
                                for h in range(wall_hist.shape[1]):
                                    wall_hist[kw, h] = 0.0
                            continue
                        if triangles is not None and kind == TRIANGLE and not wall_in_contact[kw]:
                            n_started += 1
                            started_slot = kw
                            started_group = wall_group[w]
                        wall_in_contact[kw] = 1
                        contacts += 1
                        ratio = delta / ri
                        if ratio > max_ratio:
                            max_ratio = ratio
                        lever = ri - delta
                        # wall surface velocity at the contact point p = x - lever n
                        pxw = rx - lever * nx
                        pyw = ry - lever * ny
                        pzw = rz - lever * nz
                        om = wall_omega[w]
                        ax = wall_axis[w, 0]
                        ay = wall_axis[w, 1]
                        az = wall_axis[w, 2]
                        svx = wall_vel[w, 0] + om * (ay * pzw - az * pyw)
                        svy = wall_vel[w, 1] + om * (az * pxw - ax * pzw)
                        svz = wall_vel[w, 2] + om * (ax * pyw - ay * pxw)
                        if surfaces is not None:  # conveyors: the surface moves, the wall stays
                            svx += wall_surface[w, 0]
                            svy += wall_surface[w, 1]
                            svz += wall_surface[w, 2]
                        h_old = load_history(wall_hist, kw, tangential, rolling, mepa)
                        pw = param_tuple(params, wall_row[w])
                        cfx, cfy, cfz, cax, cay, caz, cbx, cby, cbz, fn, h = contact_response(
                            pw, delta, nx, ny, nz, ri, 1.0 / imi,
                            inv_rolling[i], lever, 0.0,
                            vel[i, 0] - svx, vel[i, 1] - svy, vel[i, 2] - svz,
                            omega[i, 0], omega[i, 1], omega[i, 2], om * ax, om * ay, om * az,
                            dt, h_old, hertz, mepa, adhesive, tangential, rolling)
                        store_history(wall_hist, kw, h, tangential, rolling, mepa)
                        if ledger is not None:
                            el, dm, fr, pl, st = contact_energy(
                                pw, delta, nx, ny, nz, ri, 1.0 / imi, inv_rolling[i], lever, 0.0,
                                vel[i, 0] - svx, vel[i, 1] - svy, vel[i, 2] - svz,
                                omega[i, 0], omega[i, 1], omega[i, 2], om * ax, om * ay, om * az,
                                dt, h_old, h, hertz, mepa, adhesive, tangential, rolling)
                            e_elastic += el
                            e_damping += dm
                            e_friction += fr
                            e_plastic += pl
                            e_stiffening += st
                        fx += cfx
                        fy += cfy
                        fz += cfz
                        tx += cax
                        ty += cay
                        tz += caz
                        # reaction on the wall; torque about its axis = -(r x F + T_i)
                        wall_acc[c, w, 0] -= cfx
                        wall_acc[c, w, 1] -= cfy
                        wall_acc[c, w, 2] -= cfz
                        wall_acc[c, w, 3] -= (ax * (ry * cfz - rz * cfy) + ay * (rz * cfx - rx * cfz)
                                              + az * (rx * cfy - ry * cfx) + ax * cax + ay * cay
                                              + az * caz)
                    if triangles is not None and ended_slot >= 0:
                        # one contact ended and one began in the same group: the same contact
                        # across a seam; it goes on with its history from the next step
                        if n_ended == 1 and n_started == 1 and started_group == ended_group:
                            for h in range(wall_hist.shape[1]):
                                wall_hist[started_slot, h] = wall_hist[ended_slot, h]
                        for h in range(wall_hist.shape[1]):
                            wall_hist[ended_slot, h] = 0.0
                    force[i, 0] = fx
                    force[i, 1] = fy
                    force[i, 2] = fz
                    torque[i, 0] = tx
                    torque[i, 1] = ty
                    torque[i, 2] = tz
                    iii = inv_inertia[i]
                    vx = vel[i, 0]
                    vy = vel[i, 1]
                    vz = vel[i, 2]
                    if is_sample:
                        # synchronous velocity v(t) = v(t - dt/2) + a dt/2 for the energy
                        hx = vx + 0.5 * dt * (fx * imi + gravity[0])
                        hy = vy + 0.5 * dt * (fy * imi + gravity[1])
                        hz = vz + 0.5 * dt * (fz * imi + gravity[2])
                        wx = omega[i, 0] + 0.5 * dt * tx * iii
                        wy = omega[i, 1] + 0.5 * dt * ty * iii
                        wz = omega[i, 2] + 0.5 * dt * tz * iii
                        kinetic += 0.5 * ((hx * hx + hy * hy + hz * hz) / imi
                                          + (wx * wx + wy * wy + wz * wz) / iii)
                    vx += kick * (fx * imi + gravity[0])
                    vy += kick * (fy * imi + gravity[1])
                    vz += kick * (fz * imi + gravity[2])
                    vel[i, 0] = vx
                    vel[i, 1] = vy
                    vel[i, 2] = vz
                    omega[i, 0] += kick * tx * iii
                    omega[i, 1] += kick * ty * iii
                    omega[i, 2] += kick * tz * iii
                    xi += vx * dt
                    yi += vy * dt
                    zi += vz * dt
                    if ledger is not None:
                        e_gravity += (gravity[0] * vx + gravity[1] * vy + gravity[2] * vz) * dt / imi
                    pos[i, 0] = xi
                    pos[i, 1] = yi
                    pos[i, 2] = zi
                    v_sq = vx * vx + vy * vy + vz * vz
                    if v_sq > max_v_sq or v_sq != v_sq:  # a NaN, once seen, is kept
                        max_v_sq = v_sq
                    ddx = xi - pos_ref[i, 0]
                    ddy = yi - pos_ref[i, 1]
                    ddz = zi - pos_ref[i, 2]
                    dsq = ddx * ddx + ddy * ddy + ddz * ddz
                    if dsq > max_disp_sq or dsq != dsq:
                        max_disp_sq = dsq
                chunk_stats[c, C_MAX_RATIO] = max_ratio
                chunk_stats[c, C_CONTACTS] = contacts
                chunk_stats[c, C_MAX_DISP] = max_disp_sq
                chunk_stats[c, C_MAX_SPEED] = max_v_sq
                chunk_stats[c, C_KINETIC] = kinetic
                if ledger is not None:
                    chunk_stats[c, C_ELASTIC] += e_elastic
                    chunk_stats[c, C_DAMPING] += e_damping
                    chunk_stats[c, C_FRICTION] += e_friction
                    chunk_stats[c, C_PLASTIC] += e_plastic
                    chunk_stats[c, C_STIFFENING] += e_stiffening
                    chunk_stats[c, C_GRAVITY] = e_gravity

        # ---- 3. walls: measured force, motion; samples; guards ----------------------------
        for w in range(n_walls):
            for q in range(4):
                s = 0.0
                for c in range(n_chunks):
                    s += wall_acc[c, w, q]
                wall_measured[w, q] = s
                interval_acc[w, q] += s
            if ledger is not None:  # the wall's work on the particles over this step's motion
                energy[E_WALL] -= (wall_measured[w, 0] * wall_vel[w, 0] + wall_measured[w, 1] * wall_vel[w, 1]
                                   + wall_measured[w, 2] * wall_vel[w, 2]
                                   + wall_measured[w, 3] * wall_omega[w]) * dt
            for q in range(3):
                wall_origin[w, q] += wall_vel[w, q] * dt
            wall_angle[w] += wall_omega[w] * dt
        max_ratio = 0.0
        max_disp_sq = 0.0
        max_v_sq = 0.0
        contacts = 0.0
        kinetic = 0.0
        elastic = 0.0
        for c in range(n_chunks):
            if chunk_stats[c, C_MAX_RATIO] > max_ratio:
                max_ratio = chunk_stats[c, C_MAX_RATIO]
            if chunk_stats[c, C_MAX_DISP] > max_disp_sq or chunk_stats[c, C_MAX_DISP] != chunk_stats[c, C_MAX_DISP]:
                max_disp_sq = chunk_stats[c, C_MAX_DISP]
            if chunk_stats[c, C_MAX_SPEED] > max_v_sq or chunk_stats[c, C_MAX_SPEED] != chunk_stats[c, C_MAX_SPEED]:
                max_v_sq = chunk_stats[c, C_MAX_SPEED]
            contacts += chunk_stats[c, C_CONTACTS]
            kinetic += chunk_stats[c, C_KINETIC]
            if ledger is not None:
                elastic += chunk_stats[c, C_ELASTIC]
                energy[E_DAMPING] += chunk_stats[c, C_DAMPING]
                energy[E_FRICTION] += chunk_stats[c, C_FRICTION]
                energy[E_PLASTIC] += chunk_stats[c, C_PLASTIC]
                energy[E_GRAVITY] += chunk_stats[c, C_GRAVITY]
                energy[E_STIFFENING] += chunk_stats[c, C_STIFFENING]
        if max_ratio > interval_acc[n_walls, 0]:
            interval_acc[n_walls, 0] = max_ratio
        if max_v_sq > interval_acc[n_walls, 1] or max_v_sq != max_v_sq:
            interval_acc[n_walls, 1] = max_v_sq
        if is_sample:
            m = local_step // sample_every - 1
            for w in range(n_walls):
                for q in range(4):
                    sample_wall[m, w, q] = interval_acc[w, q] / sample_every
                    interval_acc[w, q] = 0.0
                sample_wall[m, w, W_OX] = wall_origin[w, 0]
                sample_wall[m, w, W_OY] = wall_origin[w, 1]
                sample_wall[m, w, W_OZ] = wall_origin[w, 2]
                sample_wall[m, w, W_ANGLE] = wall_angle[w]
            sample_scalar[m, S_KINETIC] = kinetic
            sample_scalar[m, S_MAX_OVERLAP] = interval_acc[n_walls, 0]
            sample_scalar[m, S_CONTACTS] = contacts
            sample_scalar[m, S_MAX_SPEED] = math.sqrt(interval_acc[n_walls, 1])
            if ledger is not None:
                sample_scalar[m, S_WALL_WORK] = energy[E_WALL]
                sample_scalar[m, S_GRAVITY_WORK] = energy[E_GRAVITY]
                sample_scalar[m, S_ELASTIC] = elastic
                sample_scalar[m, S_DAMPING] = energy[E_DAMPING]
                sample_scalar[m, S_FRICTION] = energy[E_FRICTION]
                sample_scalar[m, S_PLASTIC] = energy[E_PLASTIC]
                sample_scalar[m, S_STIFFENING] = energy[E_STIFFENING]
            interval_acc[n_walls, 0] = 0.0
            interval_acc[n_walls, 1] = 0.0
        if max_ratio > max_overlap_ratio:
            return step + 1, GUARD_OVERLAP, max_ratio
        if not (max_v_sq <= max_speed_sq):
            return step + 1, GUARD_SPEED, math.sqrt(max_v_sq)
        if max_disp_sq > half_skin_sq:
            return step + 1, REBUILD, 0.0
    return n_steps, DONE, 0.0


# a scene on one thread runs this: the same steps without the parallel region (jit.serial_twin)
advance_kernel_one_thread = serial_twin(advance_kernel)
