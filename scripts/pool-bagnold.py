#!/usr/bin/env python3
"""Pool replicas of the Bagnold campaign and test the scaling (issue: homogeneous shear,
test (a)): sigma_xy / (rho_s d^2 gamma_dot^2) at gamma_dot and 2 gamma_dot agree within 2 %.

    scripts/pool-bagnold.py DIR [DIR ...]

Each DIR holds a run's `summary.json` (`silo-verify run <case> --backend native-dem`, the
case `shear-bagnold-4e7` or `shear-bagnold-1e7` or a replica of one that differs only in
`shear.seed`). Runs are grouped by k*. Each run contributes Bagnold's scaled shear stress B
(`bagnold_shear_stress`), with the relative standard error of its block-averaged shear
stress (`averages.shear_stress`). Runs of one k* are pooled by inverse-variance weights.
The script prints each group, with the chi^2 per degree of freedom of its runs about the
pooled mean and the standard error that their scatter alone gives, then the relative
difference of the smaller k* (the faster shear, 2 gamma_dot) from the larger, with its
combined standard error: once from the block-averaged errors, once from the larger of those
and the scatter's. It exits 1 when a
directory holds no shear summary, when a group is missing, when the two groups' shear
rates are not a factor of 2 apart, or when a replica differs from the first run of its group in anything
but the seed (particles, solid fraction, shear rate, contact law, strain). Runs whose samples
average their interval (`shear.sub_sample_every`) pool with the others: the same state,
with a smaller standard error; they are marked "sub-sampled".

The verdict: the test is shown when |difference| + 3 combined standard errors < 2 %. Both
error models are printed; the exit status follows the wider one (0 shown, 3 not shown).
"""
import math
import sys

from shear_runs import NotARun, pool, run_record, scatter

# Test (a): B at gamma_dot and 2 gamma_dot agree within TOLERANCE, shown when the measured
# |difference| plus SIGMAS combined standard errors lies below it.
TOLERANCE = 0.02
SIGMAS = 3.0
BLOCK = "block-averaged errors"
# The verdict takes these: where the runs scatter more than their block errors say
# (chi^2/dof > 1), the block errors alone would claim too much.
WIDE = "the larger of block-averaged and scatter errors"


def run(path):
    r = run_record(path)
    r["same"] = r["state"] + (r["shear_rate"],)
    return r


def main(dirs):
    groups = {}
    for d in dirs:
        try:
            r = run(d)
        except NotARun as e:
            print(f"pool-bagnold: {e}", file=sys.stderr)
            return 1
        groups.setdefault(r["k_star"], []).append(r)
    for k, runs in sorted(groups.items()):
        first = runs[0]["same"]
        for r in runs[1:]:
            if r["same"] != first:
                print(f"{r['path']}: not a replica of {runs[0]['path']} (only shear.seed may differ)")
                return 1
    if len(groups) != 2:
        print(f"need runs at two k* (found {sorted(groups)})")
        return 1
    (k_lo, lo_runs), (k_hi, hi_runs) = sorted(groups.items())
    rate_ratio = lo_runs[0]["shear_rate"] / hi_runs[0]["shear_rate"]
    if abs(rate_ratio - 2.0) > 1e-9:
        print(f"the two groups shear at rates {rate_ratio:.4g} times apart (k* {k_lo:.4g} and {k_hi:.4g}): "
              "the test compares gamma_dot and 2 gamma_dot (k* four times apart)")
        return 1
    pooled = {}
    for k, runs in sorted(groups.items(), reverse=True):
        for r in runs:
            sub = ", sub-sampled" if r["sub"] else ""
            print(f"k* = {k:.4g}: {r['path']}: B = {r['b']:.4f} +- {r['se']:.4f} ({100 * r['se'] / r['b']:.2f} %), {r['steps']} steps{sub}")
        mean, se = pool(runs)
        print(f"k* = {k:.4g}, {len(runs)} runs pooled: B = {mean:.4f} +- {se:.4f} ({100 * se / mean:.2f} %)")
        if len(runs) > 1:
            chi2, se_scatter = scatter(runs, mean)
            print(
                f"k* = {k:.4g}, scatter between the {len(runs)} runs: chi^2/dof = {chi2:.2f}, "
                f"standard error of the mean from the scatter {se_scatter:.4f} ({100 * se_scatter / mean:.2f} %)"
            )
            se_wide = max(se, se_scatter)
        else:
            se_wide = se
        pooled[k] = (mean, se, se_wide)
    (k_lo, (b_lo, se_lo, wide_lo)), (k_hi, (b_hi, se_hi, wide_hi)) = sorted(pooled.items())
    diff = b_lo / b_hi - 1.0
    shown = {}
    for label, e_lo, e_hi in ((BLOCK, se_lo, se_hi), (WIDE, wide_lo, wide_hi)):
        se = (b_lo / b_hi) * math.hypot(e_lo / b_lo, e_hi / b_hi)
        print(
            f"B at k* = {k_lo:.4g} (2 gamma_dot) against k* = {k_hi:.4g} (gamma_dot), {label}: "
            f"{100 * diff:+.2f} % +- {100 * se:.2f} % ({abs(diff) / se:.2f} combined standard errors); "
            f"{100 * TOLERANCE:.0f} % is {TOLERANCE / se:.2f} combined standard errors"
        )
        bound = abs(diff) + SIGMAS * se
        shown[label] = bound < TOLERANCE
        print(
            f"  within {100 * TOLERANCE:.0f} % at {SIGMAS:.0f} combined standard errors ({label}): |difference| + {SIGMAS:.0f} se = "
            f"{100 * bound:.2f} % -> {'shown' if shown[label] else 'not shown'}; "
            f"{100 * TOLERANCE:.0f} % lies {(TOLERANCE - abs(diff)) / se:.2f} se from the difference"
        )
    if shown[WIDE]:
        print("test (a): shown")
        return 0
    print(f"test (a): not shown at {SIGMAS:.0f} standard errors with the wider errors (exit 3)")
    return 3


if __name__ == "__main__":
    if len(sys.argv) < 3:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1:]))
