"""The compiled kernels of :mod:`brm_ros.planning.search.compiled_search` (private).

The turn steps (:func:`turn_batch`, :func:`planar_update`, :func:`sweep_update`)
are compiled with IEEE division (:func:`brm_ros.planning.jit.njit`), so that
their loop over candidates is vectorised: their divisors are never 0 on valid
input (det(I₂ + A m) >= 1 for PSD A and m).

Importing this module compiles nothing yet (numba compiles each kernel on its
first call, or loads it from the cache) but imports numba:
:mod:`compiled_search` imports it only when :func:`brm_ros.planning.jit.available`.
How the loop is organised and why it gives the reference's answers: the
docstring of :mod:`compiled_search`.
"""
from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from brm_ros.planning import jit
from brm_ros.planning.roadmap._transfer_kernel import inverse_pivoted

@intrinsic
def prefetch(typingctx, array, byte_offset):
    """Ask the CPU to start loading the cache line at ``array``'s data + ``byte_offset`` [bytes].

    ``llvm.prefetch`` (read, keep in all cache levels): a hint, it changes no
    value. The label loop asks for the edge block of a node it will expand
    soon, so that the 6 × 6 transfers (66 MB at 20,000 nodes, more than the
    last-level cache) arrive while it computes.
    """
    def codegen(context, builder, signature, args):
        data = context.make_array(signature.args[0])(context, builder, args[0]).data
        byte_pointer = ir.IntType(8).as_pointer()
        address = builder.gep(builder.bitcast(data, byte_pointer), [args[1]])
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [byte_pointer] + [ir.IntType(32)] * 3), "llvm.prefetch.p0i8")
        builder.call(function, [address] + [ir.Constant(ir.IntType(32), value) for value in (0, 3, 1)])
        return context.get_dummy_value()
    return types.void(array, byte_offset), codegen


@jit.njit
def wrap_turn(turn: float) -> float:
    """(turn + π) % 2π − π (Python's float %, as motion_model.wrap_angle) with the same bits, mostly without fmod.

    For x = turn + π in [0, 2π) the remainder is x; in [2π, 4π) fmod's exact
    result is x − 2π (Sterbenz: the subtraction is exact); in (−2π, 0) it is
    Python's x + 2π. A turn between two headings in [−π, π] is always one of
    these; anything else (a start heading given outside) takes the % itself.
    """
    shifted = turn + np.pi
    two_pi = 2.0 * np.pi
    if 0.0 <= shifted < two_pi:
        pass
    elif two_pi <= shifted < 2.0 * two_pi:
        shifted = shifted - two_pi
    elif -two_pi < shifted < 0.0:
        shifted = shifted + two_pi
    else:
        shifted = shifted % two_pi
    return shifted - np.pi


@jit.njit
def on_path(target: int, r: int, record: np.ndarray, record_previous: np.ndarray, record_depth: np.ndarray,
            record_jump: np.ndarray, record_parent: np.ndarray) -> bool:
    """Whether node ``target`` is on the path of label record ``r``.

    It is when one of its records (newest first, chained by
    ``record_previous``) is an ancestor of ``r``: the ancestor of ``r`` at that
    record's depth, found by jump pointers (Myers' skew-binary scheme:
    O(log depth) steps; ``record_jump`` always points to an ancestor, so the
    walk is exact whatever the pointers). Records are append-only, so paths
    are snapshots, as the reference's tuples.
    """
    depth_r = record_depth[r]
    a = record[target]
    while a >= 0:
        depth_a = record_depth[a]
        if a < r and depth_a < depth_r:             # an ancestor was made before r, higher up
            u = r
            while record_depth[u] > depth_a:
                jump = record_jump[u]
                u = jump if record_depth[jump] >= depth_a else record_parent[u]
            if u == a:
                return True
        a = record_previous[a]
    return False


@jit.njit(ieee_division=True)
def planar_update(s00: float, s01: float, s02: float, s11: float, s12: float, s22: float, m00: float,
                   m01: float, m11: float):
    """(I + Σ M)⁻¹ Σ for M = Pᵀ m P (information on x, y only), by its block-triangular form.

    With Σ = [[A, b], [bᵀ, s]] and B = I₂ + A m, I + Σ M = [[B, 0], [bᵀ m, 1]], so
    A⁺ = B⁻¹ A, b⁺ = B⁻¹ b, s⁺ = s − bᵀ m b⁺: a 2 × 2 inverse and no
    subtraction of nearly equal terms in the x-y block (a sweep after a long
    dark stretch shrinks Σ by orders of magnitude). Upper triangles in and out.
    """
    b00 = 1.0 + (s00 * m00 + s01 * m01)              # B = I₂ + A m
    b01 = s00 * m01 + s01 * m11
    b10 = s01 * m00 + s11 * m01
    b11 = 1.0 + (s01 * m01 + s11 * m11)
    r = 1.0 / (b00 * b11 - b01 * b10)
    i00, i01, i10, i11 = b11 * r, -b01 * r, -b10 * r, b00 * r
    a00 = i00 * s00 + i01 * s01                       # A⁺ = B⁻¹ A (symmetric)
    a01 = i00 * s01 + i01 * s11
    a11 = i10 * s01 + i11 * s11
    a02 = i00 * s02 + i01 * s12                       # b⁺ = B⁻¹ b
    a12 = i10 * s02 + i11 * s12
    a22 = s22 - ((s02 * m00 + s12 * m01) * a02 + (s02 * m01 + s12 * m11) * a12)
    return a00, a01, a02, a11, a12, a22


@jit.njit(ieee_division=True)
def sweep_update(cov: np.ndarray, info: np.ndarray, info_kind: int, work: np.ndarray) -> None:
    """In place: Σ ← (I + Σ M)⁻¹ Σ, the EKF update by one UWB sweep of information M.

    ``info_kind`` (:func:`information_kinds`): 0, M = 0 (nothing in range: Σ
    unchanged, exactly as the reference's (I + Σ·0)⁻¹ Σ); 1, M = Pᵀ m P with P
    the x-y rows (ranges do not observe heading): :func:`planar_update`; 2, any M.
    The result is exactly symmetric (upper triangle mirrored).
    """
    if info_kind == 0:
        return
    if info_kind == 1:
        a00, a01, a02, a11, a12, a22 = planar_update(cov[0, 0], cov[0, 1], cov[0, 2], cov[1, 1], cov[1, 2],
                                                      cov[2, 2], info[0, 0], info[0, 1], info[1, 1])
        cov[0, 0], cov[0, 1], cov[0, 2], cov[1, 1], cov[1, 2], cov[2, 2] = a00, a01, a02, a11, a12, a22
        cov[1, 0], cov[2, 0], cov[2, 1] = a01, a02, a12
        return
    system, inverse = work[0], work[1]
    for i in range(3):
        for j in range(3):
            total = 1.0 if i == j else 0.0
            for m in range(3):
                total += cov[i, m] * info[m, j]
            system[i, j] = total
    inverse_pivoted(system, inverse)
    for i in range(3):
        for j in range(i, 3):
            total = 0.0
            for m in range(3):
                total += inverse[i, m] * cov[m, j]
            system[i, j] = total
    for i in range(3):
        for j in range(i, 3):
            cov[i, j] = system[i, j]
            cov[j, i] = system[i, j]


@jit.njit
def drive(S: np.ndarray, a00: float, a01: float, a02: float, a11: float, a12: float, a22: float, full: bool):
    """Σ after an edge: X + W (I − Σ0 Y)⁻¹ Σ0 Z for S = [[W, X], [Y, Z]] (star_product.apply_scattering).

    Σ0 and the result as their upper triangles (a00, a01, a02, a11, a12, a22);
    with ``full`` False only the x-y block (the heading entries are returned as
    0): enough for a position measure, and most candidates are rejected on it.
    All in registers, no scratch arrays: one candidate is a short chain of
    independent products, which the CPU overlaps with its neighbours'.
    """
    y00, y01, y02 = S[3, 0], S[3, 1], S[3, 2]
    y10, y11, y12 = S[4, 0], S[4, 1], S[4, 2]
    y20, y21, y22 = S[5, 0], S[5, 1], S[5, 2]
    # A = I − Σ0 Y
    q00 = 1.0 - (a00 * y00 + a01 * y10 + a02 * y20)
    q01 = -(a00 * y01 + a01 * y11 + a02 * y21)
    q02 = -(a00 * y02 + a01 * y12 + a02 * y22)
    q10 = -(a01 * y00 + a11 * y10 + a12 * y20)
    q11 = 1.0 - (a01 * y01 + a11 * y11 + a12 * y21)
    q12 = -(a01 * y02 + a11 * y12 + a12 * y22)
    q20 = -(a02 * y00 + a12 * y10 + a22 * y20)
    q21 = -(a02 * y01 + a12 * y11 + a22 * y21)
    q22 = 1.0 - (a02 * y02 + a12 * y12 + a22 * y22)
    # inner = A⁻¹ Σ0 by Gaussian elimination with partial pivoting (A's entries reach 1e5 after a dark
    # stretch: the adjugate's cofactors cancel there, elimination stays at round-off), symmetrised.
    # Rows of [A | Σ0]:
    p0, p1, p2, r00, r01, r02 = q00, q01, q02, a00, a01, a02
    t0, t1, t2, r10, r11, r12 = q10, q11, q12, a01, a11, a12
    u0, u1, u2, r20, r21, r22 = q20, q21, q22, a02, a12, a22
    if abs(t0) > abs(p0) and abs(t0) >= abs(u0):
        p0, p1, p2, r00, r01, r02, t0, t1, t2, r10, r11, r12 = t0, t1, t2, r10, r11, r12, p0, p1, p2, r00, r01, r02
    elif abs(u0) > abs(p0):
        p0, p1, p2, r00, r01, r02, u0, u1, u2, r20, r21, r22 = u0, u1, u2, r20, r21, r22, p0, p1, p2, r00, r01, r02
    f = t0 / p0
    t1, t2, r10, r11, r12 = t1 - f * p1, t2 - f * p2, r10 - f * r00, r11 - f * r01, r12 - f * r02
    f = u0 / p0
    u1, u2, r20, r21, r22 = u1 - f * p1, u2 - f * p2, r20 - f * r00, r21 - f * r01, r22 - f * r02
    if abs(u1) > abs(t1):
        t1, t2, r10, r11, r12, u1, u2, r20, r21, r22 = u1, u2, r20, r21, r22, t1, t2, r10, r11, r12
    f = u1 / t1
    u2, r20, r21, r22 = u2 - f * t2, r20 - f * r10, r21 - f * r11, r22 - f * r12
    x20, x21, x22 = r20 / u2, r21 / u2, r22 / u2
    x10, x11, x12 = (r10 - t2 * x20) / t1, (r11 - t2 * x21) / t1, (r12 - t2 * x22) / t1
    x00 = (r00 - p1 * x10 - p2 * x20) / p0
    x01 = (r01 - p1 * x11 - p2 * x21) / p0
    x02 = (r02 - p1 * x12 - p2 * x22) / p0
    n00, n11, n22 = x00, x11, x22
    n01, n02, n12 = 0.5 * (x01 + x10), 0.5 * (x02 + x20), 0.5 * (x12 + x21)
    # rows 0 and 1 of W inner
    w00, w01, w02, w10, w11, w12 = S[0, 0], S[0, 1], S[0, 2], S[1, 0], S[1, 1], S[1, 2]
    l00 = w00 * n00 + w01 * n01 + w02 * n02
    l01 = w00 * n01 + w01 * n11 + w02 * n12
    l02 = w00 * n02 + w01 * n12 + w02 * n22
    l10 = w10 * n00 + w11 * n01 + w12 * n02
    l11 = w10 * n01 + w11 * n11 + w12 * n12
    l12 = w10 * n02 + w11 * n12 + w12 * n22
    z00, z01, z10, z11, z20, z21 = S[3, 3], S[3, 4], S[4, 3], S[4, 4], S[5, 3], S[5, 4]
    o00 = S[0, 3] + (l00 * z00 + l01 * z10 + l02 * z20)
    o01 = S[0, 4] + (l00 * z01 + l01 * z11 + l02 * z21)
    o11 = S[1, 4] + (l10 * z01 + l11 * z11 + l12 * z21)
    if not full:
        return o00, o01, 0.0, o11, 0.0, 0.0
    w20, w21, w22 = S[2, 0], S[2, 1], S[2, 2]
    l20 = w20 * n00 + w21 * n01 + w22 * n02
    l21 = w20 * n01 + w21 * n11 + w22 * n12
    l22 = w20 * n02 + w21 * n12 + w22 * n22
    z02, z12, z22 = S[3, 5], S[4, 5], S[5, 5]
    o02 = S[0, 5] + (l00 * z02 + l01 * z12 + l02 * z22)
    o12 = S[1, 5] + (l10 * z02 + l11 * z12 + l12 * z22)
    o22 = S[2, 5] + (l20 * z02 + l21 * z12 + l22 * z22)
    return o00, o01, o02, o11, o12, o22


@jit.njit
def measure6(c00: float, c01: float, c02: float, c11: float, c12: float, c22: float, kind: int,
              size: int) -> float:
    """The measure of a symmetric Σ given by its upper triangle (:mod:`brm_ros.planning.search.measures`)."""
    if kind == 0:
        return c00 + c11 + c22 if size == 3 else c00 + c11
    if kind == 1:
        if size == 2:
            return c00 * c11 - c01 * c01
        return c00 * (c11 * c22 - c12 * c12) - c01 * (c01 * c22 - c12 * c02) + c02 * (c01 * c12 - c11 * c02)
    return 0.5 * (c00 + c11) + np.sqrt(0.25 * (c00 - c11) * (c00 - c11) + c01 * c01)


@jit.njit(ieee_division=True)
def turn_batch(c00, c01, c02, c11, c12, c22, steps, reads, delta, heading: float, info: np.ndarray,
                info_kind: int, down2: float, cross2: float, turn_floor2: float, per_radian2: float,
                candidates: int, work: np.ndarray, scratch: np.ndarray) -> None:
    """:func:`_turn` for the candidates of one expansion at once, in place on their Σ entries.

    The candidates are sorted by (steps, reads) in decreasing order, so the
    ones still turning at step k, and those taking a sweep, are prefixes: the
    inner loops run over independent candidates without data-dependent
    branches (the CPU overlaps them; one candidate's sweeps are a serial
    chain). The model is :func:`brm_ros.planning.roadmap.turns.propagate_turns`'s:
    n = max(round(|T| / turn_step), 1) steps of T / n, each adding the floors
    (rotated to the step's mid heading unless they are equal) and the heading
    noise, then one sweep of the node's M when round(|T| / turn_step) ≥ 1.
    """
    if candidates == 0 or steps[0] == 0:
        return
    active = candidates
    for k in range(steps[0]):
        while active > 0 and steps[active - 1] <= k:
            active -= 1
        sweeping = active
        if k == 0:
            while sweeping > 0 and not reads[sweeping - 1]:
                sweeping -= 1
        if down2 == cross2:
            for e in range(active):
                c00[e] += down2
                c11[e] += down2
                c22[e] += turn_floor2 + per_radian2 * abs(delta[e])
        else:
            for e in range(active):
                phi = heading + (k + 0.5) * delta[e]
                c, s = np.cos(phi), np.sin(phi)
                c00[e] += down2 * c * c + cross2 * s * s
                c11[e] += down2 * s * s + cross2 * c * c
                c01[e] += (down2 - cross2) * c * s
                c22[e] += turn_floor2 + per_radian2 * abs(delta[e])
        if info_kind == 1:
            m00, m01, m11 = info[0, 0], info[0, 1], info[1, 1]
            for e in range(sweeping):
                c00[e], c01[e], c02[e], c11[e], c12[e], c22[e] = planar_update(
                    c00[e], c01[e], c02[e], c11[e], c12[e], c22[e], m00, m01, m11)
        elif info_kind == 2:
            for e in range(sweeping):
                pack(c00, c01, c02, c11, c12, c22, e, scratch)
                sweep_update(scratch, info, info_kind, work)
                c00[e], c01[e], c02[e] = scratch[0, 0], scratch[0, 1], scratch[0, 2]
                c11[e], c12[e], c22[e] = scratch[1, 1], scratch[1, 2], scratch[2, 2]


@jit.njit
def pack(c00, c01, c02, c11, c12, c22, e: int, out: np.ndarray) -> None:
    """out = the symmetric Σ of candidate ``e``."""
    out[0, 0], out[0, 1], out[0, 2] = c00[e], c01[e], c02[e]
    out[1, 0], out[1, 1], out[1, 2] = c01[e], c11[e], c12[e]
    out[2, 0], out[2, 1], out[2, 2] = c02[e], c12[e], c22[e]


@jit.njit
def label_search(count: int, start: int, goal: int, start_cov: np.ndarray, start_heading: float,
                  out_start: np.ndarray, targets: np.ndarray, transfers: np.ndarray, headings: np.ndarray,
                  lengths: np.ndarray, extra_start: np.ndarray, extra_order: np.ndarray, extra_targets: np.ndarray,
                  extra_transfers: np.ndarray, extra_headings: np.ndarray, extra_lengths: np.ndarray,
                  sweep_info: np.ndarray, info_kinds: np.ndarray, noise: np.ndarray, turn_step: float, kind: int,
                  size: int, minmax: bool):
    """Sequential FIFO Alg. 2 / 3 with heading-exact turns. See the module docstring.

    One expansion in passes over the node's out-edges: gather the
    candidates with their turns, sorted by turn steps; turn them all
    (:func:`turn_batch`) and drive each edge far enough for the measure;
    then, in out-edge order as the reference, compare, skip winners on the
    label's path (:func:`on_path`) and give the others their Σ and a record.
    """
    roadmap_nodes = out_start.shape[0] - 1
    base = targets.shape[0]
    down2, cross2, turn_floor2, per_radian2 = noise[0], noise[1], noise[2], noise[3]
    # (np.empty and loops only: every other allocator is one more overload to compile on first use)
    value, worst, distance, heading = np.empty(count), np.empty(count), np.empty(count), np.empty(count)
    cov = np.empty((count, 3, 3))
    arrival = np.empty(count, np.int64)
    record = np.empty(count, np.int64)                # each node's label record
    queued = np.empty(count, np.bool_)
    for n in range(count):
        value[n], worst[n], distance[n], heading[n] = np.inf, np.inf, np.inf, 0.0
        arrival[n], record[n], queued[n] = -1, -1, False
        for i in range(3):
            for j in range(3):
                cov[n, i, j] = 0.0
    capacity = 4 * count + 16
    record_node = np.empty(capacity, np.int64)
    record_parent = np.empty(capacity, np.int64)
    record_edge = np.empty(capacity, np.int64)        # the edge the record's node was reached by
    record_previous = np.empty(capacity, np.int64)    # the same node's record before this one (-1: none)
    record_depth = np.empty(capacity, np.int64)       # edges from the start
    record_jump = np.empty(capacity, np.int64)        # an ancestor (skew-binary jump pointer, see on_path)
    records = 0
    queue = np.empty(count, np.int64)                 # ring buffer: a node is queued at most once
    head, size_q = 0, 0
    work = np.empty((2, 3, 3))
    turned = np.empty((3, 3))

    widest = 1                                         # the largest out-degree: candidate buffers
    for node in range(count):
        degree = extra_start[node + 1] - extra_start[node]
        if node < roadmap_nodes:
            degree += out_start[node + 1] - out_start[node]
        widest = max(widest, degree)
    most_steps = int(np.rint(np.pi / turn_step)) + 1
    c00, c01, c02 = np.empty(widest), np.empty(widest), np.empty(widest)
    c11, c12, c22 = np.empty(widest), np.empty(widest), np.empty(widest)
    d00, d01, d02 = np.empty(widest), np.empty(widest), np.empty(widest)     # the candidates' Σ after the edge
    d11, d12, d22 = np.empty(widest), np.empty(widest), np.empty(widest)
    delta_s, value_s = np.empty(widest), np.empty(widest)
    steps_s = np.empty(widest, np.int64)
    reads_s = np.empty(widest, np.bool_)
    S_edge = np.empty(widest, np.int64)               # per candidate (out-edge order): roadmap edge or -1 - local
    c_target, c_edge = np.empty(widest, np.int64), np.empty(widest, np.int64)
    c_heading, c_turn = np.empty(widest), np.empty(widest)
    c_steps, c_key, slot = np.empty(widest, np.int64), np.empty(widest, np.int64), np.empty(widest, np.int64)
    buckets = np.empty(2 * most_steps + 3, np.int64)
    for key in range(2 * most_steps + 3):
        buckets[key] = 0

    for i in range(3):
        for j in range(i, 3):
            cov[start, i, j] = start_cov[i, j]         # the kernels read the upper triangle
            cov[start, j, i] = start_cov[i, j]
    heading[start] = start_heading
    distance[start] = 0.0
    value[start] = measure6(cov[start, 0, 0], cov[start, 0, 1], cov[start, 0, 2], cov[start, 1, 1],
                             cov[start, 1, 2], cov[start, 2, 2], kind, size)
    worst[start] = value[start]
    record_node[0], record_parent[0], record_edge[0] = start, -1, -1
    record_previous[0], record_depth[0], record_jump[0] = -1, 0, 0
    record[start] = 0
    records = 1
    queue[0] = start
    queued[start] = True
    size_q = 1
    expansions = 0
    while size_q > 0:
        node = queue[head]
        head = (head + 1) % count
        size_q -= 1
        queued[node] = False
        expansions += 1
        if size_q > 1:                                # the edge block of the node after next, while this one computes
            upcoming = queue[(head + 1) % count]
            if upcoming < roadmap_nodes:
                block = transfers.strides[0]          # bytes per edge (288)
                for byte in range(out_start[upcoming] * block, out_start[upcoming + 1] * block, 64):
                    prefetch(transfers, byte)
        own_record = record[node]
        # The last two nodes before this one are on its path and usually its neighbours: skipped at once (the
        # rest of the path is asked of winners only, by on_path).
        parent_record = record_parent[own_record]
        parent_node = record_node[parent_record] if parent_record >= 0 else -1
        grandparent_node = record_node[record_parent[parent_record]] if parent_record > 0 else -1
        own_heading, own_worst, own_distance = heading[node], worst[node], distance[node]
        node_info, node_kind = sweep_info[node], info_kinds[node]
        first = out_start[node] if node < roadmap_nodes else 0
        last = out_start[node + 1] if node < roadmap_nodes else 0
        degree = (last - first) + (extra_start[node + 1] - extra_start[node])
        # 1. Candidates in out-edge order, with their turns.
        candidates = np.int64(0)                  # (not the literal 0: numba would compile turn_batch for it too)
        for position in range(degree):
            if position < last - first:
                edge = first + position
                target, edge_heading = targets[edge], headings[edge]
                S_edge[candidates], c_edge[candidates] = edge, edge
            else:
                local = extra_order[extra_start[node] + position - (last - first)]
                target, edge_heading = extra_targets[local], extra_headings[local]
                S_edge[candidates], c_edge[candidates] = -1 - local, base + local
            if target == parent_node or target == grandparent_node:
                continue
            turn = wrap_turn(edge_heading - own_heading)   # to (-π, π] as motion_model.wrap_angle
            if turn == -np.pi:
                turn = np.pi
            sweeps = int(np.rint(abs(turn) / turn_step))
            steps = 0 if turn == 0.0 else max(sweeps, 1)
            c_target[candidates], c_heading[candidates], c_turn[candidates] = target, edge_heading, turn
            c_steps[candidates] = steps
            c_key[candidates] = 2 * steps + (1 if sweeps >= 1 else 0)
            candidates += 1
        # 2. Sort by (steps, reads), decreasing (counting sort, stable), and turn.
        top = 0
        for e in range(candidates):
            buckets[c_key[e]] += 1
            top = max(top, c_key[e])
        offset = 0
        for key in range(top, -1, -1):
            here = buckets[key]
            buckets[key] = offset
            offset += here
        for e in range(candidates):
            p = buckets[c_key[e]]
            buckets[c_key[e]] += 1
            slot[e] = p
            steps_s[p] = c_steps[e]
            reads_s[p] = (c_key[e] & 1) == 1
            delta_s[p] = c_turn[e] / c_steps[e] if c_steps[e] > 0 else 0.0
        for key in range(top + 1):
            buckets[key] = 0
        a00, a01, a02 = cov[node, 0, 0], cov[node, 0, 1], cov[node, 0, 2]
        a11, a12, a22 = cov[node, 1, 1], cov[node, 1, 2], cov[node, 2, 2]
        for e in range(candidates):
            c00[e], c01[e], c02[e], c11[e], c12[e], c22[e] = a00, a01, a02, a11, a12, a22
        turn_batch(c00, c01, c02, c11, c12, c22, steps_s, reads_s, delta_s, own_heading, node_info, node_kind,
                    down2, cross2, turn_floor2, per_radian2, candidates, work, turned)
        # 3. Drive far enough for the measure (the measure's block; most candidates lose).
        for e in range(candidates):
            p = slot[e]
            S = transfers[S_edge[e]] if S_edge[e] >= 0 else extra_transfers[-1 - S_edge[e]]
            o00, o01, o02, o11, o12, o22 = drive(S, c00[p], c01[p], c02[p], c11[p], c12[p], c22[p], size == 3)
            value_s[e] = measure6(o00, o01, o02, o11, o12, o22, kind, size)
            d00[e], d01[e], d02[e], d11[e], d12[e], d22[e] = o00, o01, o02, o11, o12, o22
        # 4. Compare in out-edge order; winners get their full Σ and a label.
        for e in range(candidates):
            target = c_target[e]
            new_value = value_s[e]
            edge_length = lengths[S_edge[e]] if S_edge[e] >= 0 else extra_lengths[-1 - S_edge[e]]
            new_length = own_distance + edge_length
            if minmax:
                new_worst = max(new_value, own_worst)
                better = (new_worst < worst[target]) or (new_worst == worst[target] and (
                    new_value < value[target] or (new_value == value[target] and new_length < distance[target])))
            else:
                new_worst = 0.0
                better = new_value < value[target] or (new_value == value[target] and new_length < distance[target])
            if not better:
                continue
            # No node twice on a path: asked of winners only (most candidates lose), which skips
            # exactly the candidates the reference skips before computing them.
            if on_path(target, own_record, record, record_previous, record_depth, record_jump, record_parent):
                continue
            if size == 3:                             # step 3 drove the whole Σ already
                o00, o01, o02, o11, o12, o22 = d00[e], d01[e], d02[e], d11[e], d12[e], d22[e]
            else:
                p = slot[e]
                S = transfers[S_edge[e]] if S_edge[e] >= 0 else extra_transfers[-1 - S_edge[e]]
                # (size != 3 is True here; a bool, not the literal, which numba would compile drive for again)
                o00, o01, o02, o11, o12, o22 = drive(S, c00[p], c01[p], c02[p], c11[p], c12[p], c22[p], size != 3)
            value[target], worst[target], distance[target] = new_value, new_worst, new_length
            cov[target, 0, 0], cov[target, 0, 1], cov[target, 0, 2] = o00, o01, o02
            cov[target, 1, 0], cov[target, 1, 1], cov[target, 1, 2] = o01, o11, o12
            cov[target, 2, 0], cov[target, 2, 1], cov[target, 2, 2] = o02, o12, o22
            heading[target] = c_heading[e]
            arrival[target] = c_edge[e]
            if records == capacity:
                capacity *= 2
                grown_node = np.empty(capacity, np.int64)
                grown_parent = np.empty(capacity, np.int64)
                grown_edge = np.empty(capacity, np.int64)
                grown_previous = np.empty(capacity, np.int64)
                grown_depth = np.empty(capacity, np.int64)
                grown_jump = np.empty(capacity, np.int64)
                for i in range(records):              # (a loop: a slice assignment costs seconds to compile)
                    grown_node[i], grown_parent[i], grown_edge[i] = record_node[i], record_parent[i], record_edge[i]
                    grown_previous[i], grown_depth[i], grown_jump[i] = record_previous[i], record_depth[i], record_jump[i]
                record_node, record_parent, record_edge = grown_node, grown_parent, grown_edge
                record_previous, record_depth, record_jump = grown_previous, grown_depth, grown_jump
            record_node[records], record_parent[records], record_edge[records] = target, own_record, c_edge[e]
            record_previous[records], record_depth[records] = record[target], record_depth[own_record] + 1
            jump = record_jump[own_record]             # skew-binary: jump twice as far when the parent's two jumps match
            if record_depth[own_record] - record_depth[jump] == record_depth[jump] - record_depth[record_jump[jump]]:
                record_jump[records] = record_jump[jump]
            else:
                record_jump[records] = own_record
            record[target] = records
            records += 1
            if target != goal and not queued[target]:
                queue[(head + size_q) % count] = target
                queued[target] = True
                size_q += 1
    path = np.empty(0, np.int64)
    path_edges = np.empty(0, np.int64)
    if record[goal] >= 0:
        hops = 0
        r = record[goal]
        while r >= 0:
            hops += 1
            r = record_parent[r]
        path = np.empty(hops, np.int64)
        path_edges = np.empty(hops - 1, np.int64)
        r = record[goal]
        for i in range(hops - 1, -1, -1):
            path[i] = record_node[r]
            if i > 0:
                path_edges[i - 1] = record_edge[r]
            r = record_parent[r]
    return path, path_edges, expansions, cov, arrival, record, record_node, record_parent
