"""Shared parts of the filtered schemes: building S^M, S^A, F and the fused kernels."""

from __future__ import annotations

import numpy as np

from hjvision.errors import InputError
from hjvision.hj import HJScheme, specialize, use_parallel
from hjvision.kernels import prange
from hjvision.plugin import Filter, Indicator, Params, PluginSpec, plugin_field


class FilteredPairParams(Params):
    """The parameters both filtered schemes share: the pair of schemes and the filter."""

    monotone: PluginSpec = plugin_field("scheme", "llf", base=HJScheme,
                                        description="Monotone scheme S^M.")
    high_order: PluginSpec = plugin_field("scheme", "lax_wendroff", base=HJScheme,
                                          description="High-order scheme S^A (need "
                                                      "not be stable alone).")
    filter: PluginSpec = plugin_field("filter", "discontinuous",
                                      description="Filter function F.")


def _filtered_combine(sm, sa, phi, use_phi, eps_dt, out):
    """out = S^M + phi eps dt F((S^A - S^M) / (eps dt)) (phi = 1 without an indicator)."""
    n, m = out.shape
    inv = 1.0 / eps_dt
    for i in prange(n):
        smi = sm[i]
        sai = sa[i]
        phii = phi[i]
        oi = out[i]
        for j in range(m):
            base = smi[j]
            corr = eps_dt * FILTER((sai[j] - base) * inv)  # noqa: F821
            if use_phi:
                corr *= phii[j]
            oi[j] = base + corr


def max_gap_on(sm, sa, phi):
    """(max |S^A - S^M| over the nodes where phi > 0, number of those nodes)."""
    return specialize(_max_gap_on, parallel=use_parallel(sm.size))(sm, sa, phi)


def _max_gap_on(sm, sa, phi):
    n, m = sm.shape
    row_max = np.zeros(n)
    row_count = np.zeros(n)
    for i in prange(n):
        smi = sm[i]
        sai = sa[i]
        phii = phi[i]
        best = 0.0
        count = 0.0
        for j in range(m):
            if phii[j] > 0.0:
                best = max(best, abs(sai[j] - smi[j]))
                count += 1.0
        row_max[i] = best
        row_count[i] = count
    return row_max.max(), row_count.sum()


def build_pair(scheme):
    """(S^M, S^A, F) of a filtered scheme, checked."""
    p = scheme.params
    monotone = scheme.create("scheme", p.monotone, HJScheme)
    high = scheme.create("scheme", p.high_order, HJScheme)
    filt = scheme.create("filter", p.filter, Filter)
    if not monotone.monotone:
        raise InputError(f"the monotone scheme of {scheme.name!r} must be monotone; "
                         f"{monotone.name!r} is not",
                         hint="use monotone: {use: llf}")
    return monotone, high, filt


def build_indicator(scheme, spec):
    """The smoothness indicator phi of an adaptive filtered scheme."""
    return scheme.create("indicator", spec, Indicator)
