"""The label loop of :mod:`brm_ros.planning.search.bounded_search`, written once for numba and for plain Python.

Imported on first use only (by :func:`brm_ros.planning.search.bounded_search.kernel`):
when :func:`brm_ros.planning.jit.available` the functions below are compiled
(``cache=True``) as the module is imported, else they run as ordinary Python
on the same arrays, with the same answers (slowly: for small graphs and
machines without numba). No module state is rewritten after import.

The covariance arithmetic is the EKF's (:func:`brm_ros.core.ekf.covariance_step`):
predict Σ̄ = G Σ Gᵀ + R, update Σ = (I + Σ̄ M)⁻¹ Σ̄ (Gaussian elimination
with partial pivoting, as ``numpy.linalg.solve``), both symmetrised; a turn
in place is :func:`brm_ros.planning.roadmap.turns.turn_steps` (G = I, the floors
rotated to the step's mid heading, then a sweep of the node's M when the turn
takes sweeps).
"""
from __future__ import annotations

import numpy as np

from brm_ros.planning import jit

_compile = jit.njit if jit.available() else (lambda function: function)

#: Search orders of :func:`bounded_labels`.
BY_LENGTH, BY_PEAK = 0, 1
#: Outcomes of :func:`bounded_labels`.
FOUND, EXHAUSTED, OUT_OF_LABELS = 0, 1, 2


@_compile
def ekf_step(cov, G, R, M, predicted, system):
    """In place: Σ ← (I + Σ̄ M)⁻¹ Σ̄ with Σ̄ = G Σ Gᵀ + R. ``predicted``, ``system``: (3, 3) and (3, 6) scratch."""
    for i in range(3):                              # Σ̄ = G Σ Gᵀ + R
        for j in range(3):
            total = 0.0
            for a in range(3):
                inner = 0.0
                for b in range(3):
                    inner += cov[a, b] * G[j, b]
                total += G[i, a] * inner
            predicted[i, j] = total + R[i, j]
    for i in range(3):
        for j in range(i + 1, 3):
            mean = 0.5 * (predicted[i, j] + predicted[j, i])
            predicted[i, j] = mean
            predicted[j, i] = mean
    update(predicted, M, cov, system)


@_compile
def update(predicted, M, out, system):
    """out = (I + Σ̄ M)⁻¹ Σ̄, symmetrised. ``system``: (3, 6) scratch for [I + Σ̄ M | Σ̄]."""
    for i in range(3):
        for j in range(3):
            total = 1.0 if i == j else 0.0
            for a in range(3):
                total += predicted[i, a] * M[a, j]
            system[i, j] = total
            system[i, 3 + j] = predicted[i, j]
    for column in range(3):                         # elimination with partial pivoting
        pivot = column
        for row in range(column + 1, 3):
            if abs(system[row, column]) > abs(system[pivot, column]):
                pivot = row
        if pivot != column:
            for j in range(6):
                swap = system[column, j]
                system[column, j] = system[pivot, j]
                system[pivot, j] = swap
        for row in range(column + 1, 3):
            factor = system[row, column] / system[column, column]
            for j in range(column, 6):
                system[row, j] -= factor * system[column, j]
    for j in range(3):                              # back substitution
        for row in range(2, -1, -1):
            total = system[row, 3 + j]
            for k in range(row + 1, 3):
                total -= system[row, k] * out[k, j]
            out[row, j] = total / system[row, row]
    for i in range(3):
        for j in range(i + 1, 3):
            mean = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = mean
            out[j, i] = mean


@_compile
def turn_ekf_step(cov, heading, delta, k, reads, info, noise, predicted, system):
    """In place: step ``k`` of a turn of ``delta`` per step from ``heading`` (then a sweep of ``info`` if ``reads``)."""
    down2, cross2, turn_floor2, per_radian2 = noise[0], noise[1], noise[2], noise[3]
    phi = heading + (k + 0.5) * delta
    c, s = np.cos(phi), np.sin(phi)
    for i in range(3):
        for j in range(3):
            predicted[i, j] = cov[i, j]
    predicted[0, 0] += down2 * c * c + cross2 * s * s
    predicted[1, 1] += down2 * s * s + cross2 * c * c
    predicted[0, 1] += (down2 - cross2) * c * s
    predicted[1, 0] = predicted[0, 1]
    predicted[2, 2] += turn_floor2 + per_radian2 * abs(delta)
    if reads:
        update(predicted, info, cov, system)
    else:
        for i in range(3):
            for j in range(3):
                cov[i, j] = predicted[i, j]


@_compile
def peak_within(cov, peak, bound):
    """(the larger of ``peak`` and tr Σxy of ``cov``, whether that tr Σxy keeps ``bound``) after one step."""
    trace = cov[0, 0] + cov[1, 1]
    return max(peak, trace), not trace > bound


@_compile
def grown_entries(entry_cost, entry_cov, entry_next, entry_label, entries, capacity):
    """The dominance table's arrays copied into arrays of ``capacity`` rows (the first ``entries`` kept)."""
    grown_cost = np.empty(capacity)
    grown_cov = np.empty((capacity, 9))
    grown_next = np.empty(capacity, np.int64)
    grown_label = np.empty(capacity, np.int64)
    for e in range(entries):
        grown_cost[e], grown_next[e], grown_label[e] = entry_cost[e], entry_next[e], entry_label[e]
        for i in range(9):
            grown_cov[e, i] = entry_cov[e, i]
    return grown_cost, grown_cov, grown_next, grown_label


@_compile
def least_eigenvalue(d00, d01, d02, d11, d12, d22):
    """Smallest eigenvalue of a symmetric 3 × 3 (closed form, Smith 1961)."""
    off = d01 * d01 + d02 * d02 + d12 * d12
    if off == 0.0:
        return min(d00, min(d11, d22))
    q = (d00 + d11 + d22) / 3.0
    p = np.sqrt(((d00 - q) ** 2 + (d11 - q) ** 2 + (d22 - q) ** 2 + 2.0 * off) / 6.0)
    b00, b11, b22 = (d00 - q) / p, (d11 - q) / p, (d22 - q) / p
    b01, b02, b12 = d01 / p, d02 / p, d12 / p
    half_det = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
    half_det = min(1.0, max(-1.0, half_det))
    angle = np.arccos(half_det) / 3.0
    return q + 2.0 * p * np.cos(angle + 2.0 * np.pi / 3.0)


@_compile
def covers(flat, cov, sign, ratio, rtol):
    """``sign`` = 1: whether Σ_flat ⪯ (1 + ratio) Σ; ``sign`` = −1: whether Σ ⪯ (1 + ratio) Σ_flat.

    ``flat``: a stored Σ, (9,) row-major; ``cov``: (3, 3). Differences down
    to −``rtol`` × the largest entry of either are accepted (round-off).
    """
    scale = 0.0
    for i in range(3):
        for j in range(3):
            scale = max(scale, max(abs(flat[3 * i + j]), abs(cov[i, j])))
    slack = rtol * scale
    # D = (larger side) − (smaller side), the larger scaled by 1 + ratio
    if sign > 0:
        grow_cov, grow_flat = 1.0 + ratio, 1.0
    else:
        grow_cov, grow_flat = 1.0, 1.0 + ratio
    d00 = sign * (grow_cov * cov[0, 0] - grow_flat * flat[0])
    d11 = sign * (grow_cov * cov[1, 1] - grow_flat * flat[4])
    d22 = sign * (grow_cov * cov[2, 2] - grow_flat * flat[8])
    if d00 < -slack or d11 < -slack or d22 < -slack:
        return False
    d01 = sign * (grow_cov * cov[0, 1] - grow_flat * flat[1])
    d02 = sign * (grow_cov * cov[0, 2] - grow_flat * flat[2])
    d12 = sign * (grow_cov * cov[1, 2] - grow_flat * flat[5])
    return least_eigenvalue(d00, d01, d02, d11, d12, d22) >= -slack


@_compile
def _heap_push(keys, ties, items, size, key, tie, item):
    position = size
    while position > 0:
        parent = (position - 1) // 2
        if keys[parent] < key or (keys[parent] == key and (ties[parent] < tie or (
                ties[parent] == tie and items[parent] < item))):
            break
        keys[position], ties[position], items[position] = keys[parent], ties[parent], items[parent]
        position = parent
    keys[position], ties[position], items[position] = key, tie, item


@_compile
def _heap_pop(keys, ties, items, size):
    """Remove the root (size ≥ 1; the caller reads it first) and restore the heap of size − 1."""
    size -= 1
    key, tie, item = keys[size], ties[size], items[size]
    position = 0
    while True:
        child = 2 * position + 1
        if child >= size:
            break
        if child + 1 < size and (keys[child + 1] < keys[child] or (keys[child + 1] == keys[child] and (
                ties[child + 1] < ties[child] or (ties[child + 1] == ties[child] and items[child + 1] < items[child])))):
            child += 1
        if key < keys[child] or (key == keys[child] and (tie < ties[child] or (
                tie == ties[child] and item <= items[child]))):
            break
        keys[position], ties[position], items[position] = keys[child], ties[child], items[child]
        position = child
    keys[position], ties[position], items[position] = key, tie, item


@_compile
def _dominated(head, entry_cost, entry_cov, entry_next, entry_label, label_dead, state, cost, cov, ratio, rtol,
               cost_tolerance):
    """Whether a kept entry of ``state`` has cost ≤ ``cost`` and Σ ⪯ (1 + ratio) ``cov``; unlinks the entries the
    new one beats exactly (cost ≤ and Σ ⪯).

    Returns (dominated, the number of live labels unlinked).
    """
    removed = 0
    previous = -1
    entry = head[state]
    while entry >= 0:
        following = entry_next[entry]
        if entry_cost[entry] <= cost + cost_tolerance and covers(entry_cov[entry], cov, 1.0, ratio, rtol):
            return True, removed
        if cost <= entry_cost[entry] + cost_tolerance and covers(entry_cov[entry], cov, -1.0, 0.0, rtol):
            if previous >= 0:                       # the new label dominates this entry (exactly): unlink it
                entry_next[previous] = following
            else:
                head[state] = following
            if entry_label[entry] >= 0 and not label_dead[entry_label[entry]]:
                label_dead[entry_label[entry]] = True
                removed += 1                        # (a live label: the beam's count)
            entry = following
            continue
        previous = entry
        entry = following
    return False, removed


@_compile
def _grow_int(values, size):
    grown = np.empty(size, np.int64)
    for i in range(values.shape[0]):
        grown[i] = values[i]
    return grown


@_compile
def bounded_labels(mode, bound, start, goal, start_cov, start_heading, out_start, out_edge, out_target, out_length,
                   out_heading, out_store, out_first, out_last, G0, R0, M0, G1, R1, M1, sweep_info, noise,
                   turn_step, estimate, edge_count, ratio, rtol, cost_tolerance, label_budget, beam):
    """Label search over (node, arrival edge) with dominance after the turn and after the drive.

    Parameters
    ----------
    mode : int
        :data:`BY_LENGTH`: labels in order of length + ``estimate`` (A*), every
        step's tr Σxy ≤ ``bound``; :data:`BY_PEAK`: in order of the largest tr
        Σxy so far (ties: length), steps over ``bound`` dropped too.
    bound : float
        Largest tr Σxy [m²] of any step.
    start, goal : int
    start_cov : ndarray, shape (3, 3)
    start_heading : float
    out_start : ndarray of int, shape (N + 1,)
        Node i's out-slots are ``out_start[i]:out_start[i + 1]``; per slot:
        ``out_edge`` (query edge id, < ``edge_count``), ``out_target``,
        ``out_length`` [m], ``out_heading`` [rad], ``out_store`` (0: the
        steps ``out_first:out_last`` of G0/R0/M0, 1: of G1/R1/M1).
    G0, R0, M0, G1, R1, M1 : ndarray, shape (T, 3, 3)
        The two step stores (roadmap, query).
    sweep_info : ndarray, shape (N, 3, 3)
        M of one sweep at each node (the turns' sweeps).
    noise : ndarray, shape (4,)
        down_floor², cross_floor², turn_floor², turn_per_sqrt_radian².
    turn_step : float
        Radians turned per sweep.
    estimate : ndarray, shape (N,)
        Lower bound on the length still to go [m] (0 at the goal; inf: the
        goal is not reachable from the node, which takes no label).
    edge_count : int
    ratio, rtol : float
        A move is dropped when a kept one at the same state has cost ≤ and
        Σ_kept ⪯ (1 + ratio) Σ (up to rtol × the entries' scale: round-off).
    label_budget : int
    beam : int
        0: exact. k > 0: at most k labels per arrival state; a new label that
        no kept one dominates then takes the place of the kept one with the
        largest tr Σxy if its own is smaller (that one is dropped; its entry
        still prunes what it dominates), else it is dropped itself (a heuristic: every walk
        it returns keeps the bound, but a shorter one may have been dropped).

    Returns
    -------
    outcome, goal_label, labels, expansions, pruned, label_node, label_edge, label_parent, label_length,
    label_peak, label_cov (labels, 9), label_dead, frontier
        ``frontier``: the key of the last label taken (BY_LENGTH, beam 0: no
        walk to the goal that keeps the bound is shorter; inf when none was
        taken).
    """
    capacity = 1024
    label_node = np.empty(capacity, np.int64)
    label_edge = np.empty(capacity, np.int64)
    label_parent = np.empty(capacity, np.int64)
    label_length = np.empty(capacity)
    label_peak = np.empty(capacity)
    label_heading = np.empty(capacity)
    label_cov = np.empty((capacity, 9))
    label_dead = np.zeros(capacity, np.bool_)
    entry_capacity = 2048
    entry_cost = np.empty(entry_capacity)
    entry_cov = np.empty((entry_capacity, 9))
    entry_next = np.empty(entry_capacity, np.int64)
    entry_label = np.empty(entry_capacity, np.int64)
    entries = np.int64(0)        # (np.int64, not literals: numba would compile the helpers for each literal too)
    depart_head = np.full(edge_count, -1, np.int64)
    arrive_head = np.full(edge_count, -1, np.int64)
    arrive_live = np.zeros(edge_count, np.int64)       # live labels per arrival state (the beam's count)
    frontier = np.inf
    heap_key = np.empty(capacity)
    heap_tie = np.empty(capacity)
    heap_item = np.empty(capacity, np.int64)
    heap_size = np.int64(0)
    cov = np.empty((3, 3))
    predicted = np.empty((3, 3))
    system = np.empty((3, 6))
    turned = np.empty((3, 3))

    label_node[0], label_edge[0], label_parent[0] = start, -1, -1
    label_length[0] = 0.0
    label_peak[0] = start_cov[0, 0] + start_cov[1, 1]
    label_heading[0] = start_heading
    for i in range(3):
        for j in range(3):
            label_cov[0, 3 * i + j] = start_cov[i, j]
    labels = np.int64(1)
    first_key = estimate[start] if mode == BY_LENGTH else label_peak[0]
    _heap_push(heap_key, heap_tie, heap_item, heap_size, first_key, 0.0, np.int64(0))
    heap_size = np.int64(1)
    expansions = 0
    pruned = 0
    outcome = EXHAUSTED
    goal_label = -1
    while heap_size > 0:
        label = heap_item[0]
        key = heap_key[0]
        _heap_pop(heap_key, heap_tie, heap_item, heap_size)
        heap_size -= 1
        if label_dead[label]:
            continue
        frontier = key
        node = label_node[label]
        if node == goal:
            outcome = FOUND
            goal_label = label
            break
        expansions += 1
        length, peak, heading = label_length[label], label_peak[label], label_heading[label]
        for slot in range(out_start[node], out_start[node + 1]):
            edge = out_edge[slot]
            target = out_target[slot]
            if estimate[target] == np.inf:          # no way on to the goal from there
                pruned += 1
                continue
            for i in range(3):
                for j in range(3):
                    turned[i, j] = label_cov[label, 3 * i + j]
            # 1. The turn in place onto the edge, step by step (turns.turn_steps).
            turn = out_heading[slot] - heading
            turn = (turn + np.pi) % (2.0 * np.pi) - np.pi
            if turn == -np.pi:
                turn = np.pi
            sweeps = int(np.rint(abs(turn) / turn_step))
            steps = 0 if turn == 0.0 else max(sweeps, 1)
            delta = turn / steps if steps > 0 else 0.0
            new_peak = peak
            feasible = True
            for k in range(steps):
                turn_ekf_step(turned, heading, delta, k, sweeps >= 1, sweep_info[node], noise, predicted, system)
                new_peak, feasible = peak_within(turned, new_peak, bound)
                if not feasible:
                    break
            if not feasible:
                pruned += 1
                continue
            # 2. Dominance on the departing state (the edge, after the turn): labels that arrived by different
            #    edges meet here.
            if beam == 0:                           # (the beam bounds the labels itself: its lists stay short)
                cost = length if mode == BY_LENGTH else new_peak
                dominated, _ = _dominated(depart_head, entry_cost, entry_cov, entry_next, entry_label, label_dead, edge,
                                          cost, turned, ratio, rtol, cost_tolerance)
                if dominated:
                    pruned += 1
                    continue
                if entries + 2 > entry_capacity:
                    entry_capacity *= 2
                    entry_cost, entry_cov, entry_next, entry_label = grown_entries(
                        entry_cost, entry_cov, entry_next, entry_label, entries, entry_capacity)
                entry_cost[entries] = cost
                for i in range(3):
                    for j in range(3):
                        entry_cov[entries, 3 * i + j] = turned[i, j]
                entry_next[entries] = depart_head[edge]
                entry_label[entries] = -1
                depart_head[edge] = entries
                entries += 1
            # 3. The drive, step by step.
            for i in range(3):
                for j in range(3):
                    cov[i, j] = turned[i, j]
            for t in range(out_first[slot], out_last[slot]):
                if out_store[slot] == 0:
                    ekf_step(cov, G0[t], R0[t], M0[t], predicted, system)
                else:
                    ekf_step(cov, G1[t], R1[t], M1[t], predicted, system)
                new_peak, feasible = peak_within(cov, new_peak, bound)
                if not feasible:
                    break
            if not feasible:
                pruned += 1
                continue
            # 4. Dominance on the arrival state (the edge, at its end), then a label.
            new_length = length + out_length[slot]
            cost = new_length if mode == BY_LENGTH else new_peak
            dominated, removed = _dominated(arrive_head, entry_cost, entry_cov, entry_next, entry_label, label_dead,
                                            edge, cost, cov, ratio, rtol, cost_tolerance)
            arrive_live[edge] -= removed
            if dominated:
                pruned += 1
                continue
            if beam > 0 and arrive_live[edge] >= beam:
                # the beam is full: replace its most uncertain label (largest tr Σxy) if this one is less so
                worst_entry, worst_trace = -1, cov[0, 0] + cov[1, 1]
                entry = arrive_head[edge]
                while entry >= 0:
                    if not label_dead[entry_label[entry]]:
                        trace = entry_cov[entry, 0] + entry_cov[entry, 4]
                        if trace > worst_trace:
                            worst_entry, worst_trace = entry, trace
                    entry = entry_next[entry]
                if worst_entry < 0:
                    continue
                # dropped, but its entry stays: what it dominates is not worth a place either
                label_dead[entry_label[worst_entry]] = True
                arrive_live[edge] -= 1
            if labels >= label_budget:
                outcome = OUT_OF_LABELS
                break
            if labels + 1 > capacity:
                capacity *= 2
                label_node = _grow_int(label_node, capacity)
                label_edge = _grow_int(label_edge, capacity)
                label_parent = _grow_int(label_parent, capacity)
                heap_item = _grow_int(heap_item, capacity)
                grown = np.empty(capacity)
                grown_peak = np.empty(capacity)
                grown_heading = np.empty(capacity)
                grown_key = np.empty(capacity)
                grown_tie = np.empty(capacity)
                grown_cov = np.empty((capacity, 9))
                grown_dead = np.zeros(capacity, np.bool_)
                for e in range(labels):
                    grown[e], grown_peak[e], grown_heading[e] = label_length[e], label_peak[e], label_heading[e]
                    grown_dead[e] = label_dead[e]
                    for i in range(9):
                        grown_cov[e, i] = label_cov[e, i]
                for e in range(heap_size):
                    grown_key[e], grown_tie[e] = heap_key[e], heap_tie[e]
                label_length, label_peak, label_heading, label_cov, label_dead = \
                    grown, grown_peak, grown_heading, grown_cov, grown_dead
                heap_key, heap_tie = grown_key, grown_tie
            if entries + 1 > entry_capacity:
                entry_capacity *= 2
                entry_cost, entry_cov, entry_next, entry_label = grown_entries(
                    entry_cost, entry_cov, entry_next, entry_label, entries, entry_capacity)
            label_node[labels], label_edge[labels], label_parent[labels] = target, edge, label
            label_length[labels], label_peak[labels], label_heading[labels] = new_length, new_peak, out_heading[slot]
            label_dead[labels] = False
            for i in range(3):
                for j in range(3):
                    label_cov[labels, 3 * i + j] = cov[i, j]
            entry_cost[entries] = cost
            for i in range(9):
                entry_cov[entries, i] = label_cov[labels, i]
            entry_next[entries] = arrive_head[edge]
            entry_label[entries] = labels
            arrive_head[edge] = entries
            arrive_live[edge] += 1
            entries += 1
            if mode == BY_LENGTH:
                _heap_push(heap_key, heap_tie, heap_item, heap_size, new_length + estimate[target], new_length, labels)
            else:
                _heap_push(heap_key, heap_tie, heap_item, heap_size, new_peak, new_length, labels)
            heap_size += 1
            labels += 1
        if outcome == OUT_OF_LABELS:
            break
    return (outcome, goal_label, labels, expansions, pruned, label_node[:labels], label_edge[:labels],
            label_parent[:labels], label_length[:labels], label_peak[:labels], label_cov[:labels], label_dead[:labels],
            frontier)


@_compile
def floor_peaks(out_first, out_last, out_store, G0, R0, M0, G1, R1, M1):
    """Per out-slot: the largest tr Σxy [m²] along the edge's drive from Σ = 0 at its start. Shape (S,).

    A lower bound on the drive's largest tr Σxy from any start belief (the EKF
    steps are monotone in the PSD order and every Σ ⪰ 0): an edge whose floor
    is over the bound is driven by no feasible walk.
    """
    slots = out_first.shape[0]
    peaks = np.empty(slots)
    cov = np.empty((3, 3))
    predicted = np.empty((3, 3))
    system = np.empty((3, 6))
    for slot in range(slots):
        for i in range(3):
            for j in range(3):
                cov[i, j] = 0.0
        peak = 0.0
        for t in range(out_first[slot], out_last[slot]):
            if out_store[slot] == 0:
                ekf_step(cov, G0[t], R0[t], M0[t], predicted, system)
            else:
                ekf_step(cov, G1[t], R1[t], M1[t], predicted, system)
            peak = max(peak, cov[0, 0] + cov[1, 1])
        peaks[slot] = peak
    return peaks
