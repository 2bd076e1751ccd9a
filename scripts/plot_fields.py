#!/usr/bin/env python3
"""Plot a run's fields.h5 with h5py + matplotlib (pip install h5py matplotlib).

    scripts/plot_fields.py runs/silo-paper/native-dem/fields.h5 [out.png]

Left: discharged mass fraction against time (paper Figures 2, 4, 5). Middle: midplane
speed (Figure 3). Right: v_z at the outlet-profile height (Figure 7b).
"""
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def main(path, out):
    with h5py.File(path, "r") as f:
        t = f["discharge/time"][:]
        m = f["discharge/mass_fraction"][:]
        x, z = f["midplane/x"][:], f["midplane/z"][:]
        speed = f["midplane/speed"][:]
        px, pvz = f["profile/x"][:], f["profile/vz"][:]
        title = f"{f.attrs.get('case', '')} ({f.attrs.get('backend', '')})"
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.5))
    ax[0].plot(t, m)
    ax[0].set(xlabel="t / sqrt(d/g)", ylabel="m_d / m_0", title="discharged mass")
    im = ax[1].pcolormesh(x, z, np.ma.masked_invalid(speed), shading="nearest")
    ax[1].set(xlabel="x / d", ylabel="z / d", title="|v| / sqrt(g d), midplane", aspect="equal")
    fig.colorbar(im, ax=ax[1])
    ax[2].plot(px, pvz[0], "o-")
    ax[2].set(xlabel="x / d", ylabel="v_z / sqrt(g d)", title="outlet profile")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(out)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "fields.png")
