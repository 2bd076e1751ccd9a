#!/usr/bin/env python3
"""How Bagnold's scaled shear stress approaches the rigid limit: B = sigma_xy /
(rho_s d^2 gamma_dot^2) against the contact stiffness k* = k_n / (rho_s d^3 gamma_dot^2) of
one homogeneous-shear state (issue: homogeneous shear, test (a)).

    scripts/bagnold-ladder.py [--fit-max-coordination Z] [--pair K_LO K_HI] DIR [DIR ...]

Each DIR holds a finished run's `summary.json` (`silo-verify run <case> --backend
native-dem`): the Bagnold campaign's cases `shear-bagnold-4e7`, `shear-bagnold-1e7`, their
replicas and the softness ladder's cases, which differ only in `shear.seed` and
`shear.k_star` (the script exits 1 when anything else differs: particles, solid fraction,
friction, restitution, contact law, strain). Runs are grouped by k*; each group's B is
pooled by inverse-variance weights of the runs' block-averaged standard errors (as
`pool-bagnold.py` does), its coordination number Z (contacts per particle) is the plain
mean of its runs'.

The softness law fitted is that of binary collisions of finite duration: the stress
deviates from the hard-sphere one in proportion to the fraction of time a particle spends
in contact, which is the coordination number,

    B(k*) = B_rigid + c Z(k*),        Z ~ t_c gamma_dot ~ k*^(-1/2) in the collisional regime,

a weighted least-squares line through the groups with Z at or below --fit-max-coordination
(default: every group). The script prints the groups, the fit with its covariance and
chi^2 per degree of freedom, each group's residual, and for --pair (default 1e7 4e7, the
issue's gamma_dot and 2 gamma_dot pair) the difference B(K_LO)/B(K_HI) - 1 that the fitted
law gives from the two groups' measured Z, with its standard error from the fit, beside
the difference the two groups measure directly. Where the groups scatter about the line
more than their errors say (chi^2/dof > 1), the fit's covariance is scaled by chi^2/dof.
Each fit is done twice: with the block-averaged errors, and with the larger of those and
the standard error from the scatter between a group's runs.
"""
import math
import sys

from shear_runs import STATE, NotARun, pool, run_record, scatter


def pooled_groups(runs):
    groups = {}
    for r in runs:
        groups.setdefault(r["k_star"], []).append(r)
    out = []
    for k, rs in sorted(groups.items()):
        b, se = pool(rs)
        wide = max(se, scatter(rs, b)[1]) if len(rs) > 1 else se
        out.append({
            "k_star": k,
            "n": len(rs),
            "b": b,
            "se": se,
            "se_wide": wide,
            "z": sum(r["z"] for r in rs) / len(rs),
        })
    return out


def fit_line(points, err="se"):
    """Weighted least squares B = b0 + c Z with the errors `err` of each point ("se" the
    block-averaged, "se_wide" the larger of those and the scatter between runs):
    (b0, c, covariance, chi^2/dof)."""
    w = [1.0 / p[err] ** 2 for p in points]
    s = sum(w)
    sx = sum(wi * p["z"] for wi, p in zip(w, points))
    sy = sum(wi * p["b"] for wi, p in zip(w, points))
    sxx = sum(wi * p["z"] ** 2 for wi, p in zip(w, points))
    sxy = sum(wi * p["z"] * p["b"] for wi, p in zip(w, points))
    det = s * sxx - sx * sx
    b0 = (sxx * sy - sx * sxy) / det
    c = (s * sxy - sx * sy) / det
    cov = [[sxx / det, -sx / det], [-sx / det, s / det]]
    chi2 = sum(((p["b"] - b0 - c * p["z"]) / p[err]) ** 2 for p in points)
    dof = len(points) - 2
    return b0, c, cov, chi2 / dof if dof > 0 else float("nan")


def relative_difference(b0, c, cov, z_lo, z_hi):
    """B(z_lo)/B(z_hi) - 1 on the fitted line, and its standard error (linear propagation)."""
    lo, hi = b0 + c * z_lo, b0 + c * z_hi
    d = lo / hi - 1.0
    # gradients of lo/hi with respect to (b0, c)
    g = [(hi - lo) / hi ** 2, (z_lo * hi - z_hi * lo) / hi ** 2]
    var = sum(g[i] * cov[i][j] * g[j] for i in range(2) for j in range(2))
    return d, math.sqrt(max(var, 0.0))


def main(argv):
    z_max = math.inf
    pair = (1e7, 4e7)
    dirs = []
    it = iter(argv)
    try:
        for a in it:
            if a == "--fit-max-coordination":
                z_max = float(next(it))
            elif a == "--pair":
                pair = (float(next(it)), float(next(it)))
            else:
                dirs.append(a)
    except (StopIteration, ValueError):
        print("bagnold-ladder: --fit-max-coordination takes a number, --pair two k* values", file=sys.stderr)
        return 2
    if not dirs:
        print(__doc__)
        return 2
    try:
        runs = [run_record(d) for d in dirs]
    except NotARun as e:
        print(f"bagnold-ladder: {e}", file=sys.stderr)
        return 1
    for r in runs[1:]:
        if r["state"] != runs[0]["state"]:
            print(f"bagnold-ladder: {r['path']}: not the state of {runs[0]['path']} "
                  f"(only shear.seed and shear.k_star may differ: {', '.join(STATE)})", file=sys.stderr)
            return 1
    groups = pooled_groups(runs)
    fitted = [g for g in groups if g["z"] <= z_max]
    if len(fitted) < 3:
        print(f"bagnold-ladder: {len(fitted)} groups with Z <= {z_max}: a line and its chi^2 need three or more", file=sys.stderr)
        return 1
    by_k = {g["k_star"]: g for g in groups}
    lo, hi = by_k.get(pair[0]), by_k.get(pair[1])
    for err, label in (("se", "block-averaged errors"),
                       ("se_wide", "the larger of block-averaged and scatter errors")):
        b0, c, cov, chi2 = fit_line(fitted, err)
        # Birge ratio: where the points scatter more than their errors say (chi^2/dof > 1),
        # the fit's covariance is scaled up by chi^2/dof, never down
        birge = max(1.0, chi2) if math.isfinite(chi2) else 1.0
        cov = [[birge * x for x in row] for row in cov]
        print(f"## {label}")
        print()
        print("| k* | runs | B pooled | Z | B fitted | residual / se |")
        print("|---|---|---|---|---|---|")
        for g in sorted(groups, key=lambda g: -g["k_star"]):
            pred = b0 + c * g["z"]
            mark = "" if g["z"] <= z_max else " (not fitted)"
            print(f"| {g['k_star']:.4g} | {g['n']} | {g['b']:.4f} ± {g[err]:.4f} ({100 * g[err] / g['b']:.2f} %) "
                  f"| {g['z']:.4f} | {pred:.4f} | {(g['b'] - pred) / g[err]:+.2f}{mark} |")
        print()
        print(f"fit over {len(fitted)} groups (Z <= {z_max}): B = B_rigid + c Z, "
              f"B_rigid = {b0:.4f} ± {math.sqrt(cov[0][0]):.4f}, c = {c:.3f} ± {math.sqrt(cov[1][1]):.3f} "
              f"(c / B_rigid = {c / b0:.3f}), chi^2/dof = {chi2:.2f} ({len(fitted) - 2} degrees of freedom; "
              f"the errors of the fit scaled by sqrt({birge:.2f}))")
        if lo is None or hi is None:
            print(f"pair {pair[0]:.4g}, {pair[1]:.4g}: not both among the groups")
            print()
            continue
        d_fit, se_fit = relative_difference(b0, c, cov, lo["z"], hi["z"])
        d_meas = lo["b"] / hi["b"] - 1.0
        se_meas = (lo["b"] / hi["b"]) * math.hypot(lo[err] / lo["b"], hi[err] / hi["b"])
        print(f"B at k* = {pair[0]:.4g} against k* = {pair[1]:.4g}: measured {100 * d_meas:+.2f} % ± {100 * se_meas:.2f} %; "
              f"the fitted law {100 * d_fit:+.2f} % ± {100 * se_fit:.2f} % (2 % is {abs(0.02 - d_fit) / se_fit:.1f} of its standard errors away)")
        for g in (lo, hi):
            d, se = relative_difference(b0, c, cov, g["z"], 0.0)
            print(f"B at k* = {g['k_star']:.4g} above the fitted rigid limit: {100 * d:+.2f} % ± {100 * se:.2f} %")
        print()
    return 0

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
