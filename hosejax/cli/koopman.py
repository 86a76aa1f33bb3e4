"""`hosejax koopman`: Koopman modes and frequencies (DMD) of a snapshot file, batched over trials."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from hosejax.cli.common import UsageError, count, input_file, number

__all__ = ["add_parser", "run"]

#: the one line `hosejax --help` shows for this command
HELP = "Koopman modes and frequencies (DMD) of a snapshot file, batched over trials"


def add_parser(sub) -> None:
    ko = sub.add_parser(
        "koopman",
        help=HELP,
        description="Koopman/DMD analysis of every trial of a snapshot file in one vmapped kernel: "
        "the thesis's companion-matrix Arnoldi method (5.13)-(5.22), SVD-based DMD or exact DMD.",
    )
    ko.add_argument("snapshots", metavar="SNAPSHOTS.h5")
    ko.add_argument(
        "--method", choices=("companion", "svd", "exact"), default="svd", help="default svd"
    )
    ko.add_argument(
        "--rank",
        type=count(1, words=("auto",)),
        default=None,
        metavar="R|auto",
        help="truncation rank, or auto (Gavish-Donoho optimal hard threshold)",
    )
    ko.add_argument(
        "--energy",
        type=number(0, 1, exclusive="lo"),
        default=None,
        metavar="F",
        help="keep the singular values holding this fraction of the energy",
    )
    ko.add_argument(
        "--out", default=None, metavar="FILE", help="default koopman.h5 beside the snapshots"
    )
    ko.add_argument("--force", action="store_true", help="replace an existing output file")
    ko.add_argument(
        "--json", action="store_true", help="print the summary (every trial) as one JSON object"
    )
    ko.set_defaults(run=run)


def _dmd_settings(args):
    from hosejax.koopman.dmd import DMDSettings

    rank, auto = None, False
    if args.rank == "auto":
        auto = True
    elif args.rank is not None:
        rank = int(args.rank)  # a whole number >= 1 (its type)
    if args.rank is not None and args.energy is not None:
        raise UsageError("give --rank or --energy, not both")
    try:
        return DMDSettings(method=args.method, rank=rank, energy=args.energy, auto=auto)
    except ValueError as err:
        raise UsageError(str(err)) from None


def run(args) -> int:
    from hosejax.h5files import check_output
    from hosejax.koopman.files import analyse, write_koopman

    settings = _dmd_settings(args)
    snapshots = input_file(
        args.snapshots,
        "a snapshot file",
        "give the .h5 hosejax track wrote (hosejax track ... --out)",
    )
    out = Path(args.out) if args.out else Path(args.snapshots).with_name("koopman.h5")
    check_output(out, args.force, "Koopman")
    a = analyse(snapshots, settings)
    write_koopman(out, a, settings, force=args.force)
    for ws in a["warnings"]:
        for w in ws:
            logging.getLogger("hosejax.koopman").warning("warning: %s", w)
    if args.json:
        print(json.dumps(koopman_record(a, settings, out)))
        return 0
    print_summary(a, settings, out)
    return 0


def print_summary(a: dict, settings, out: Path) -> None:
    """The per-trial summary on stdout: rank, condition number, mean mode and leading modes."""
    from hosejax.koopman.results import NORM_SHARE, PERSISTENCE_FACTOR, is_pair, leading_modes
    from hosejax.plots.koopman import DIMENSIONLESS

    frames = _frames(a)
    unit = str(a.get("time_units", "s"))
    seconds = unit == "s"
    if seconds:
        header = f"dt = {a['dt']:g} s, Nyquist {0.5 / a['dt']:g} Hz"
    elif unit in DIMENSIONLESS:
        header = f"dt = {a['dt']:g} (dimensionless time), Nyquist pi/dt = {np.pi / a['dt']:g} per unit time"
    else:
        header = f"dt = {a['dt']:g} {unit}, Nyquist pi/dt = {np.pi / a['dt']:g} rad/{unit}"
    lines = [f"{settings.method} DMD of {a['source']} ({header}):"]
    eigs, all_norms, means = a["eigenvalues"], a["mode_norms"], a["mean_mode"]
    ranks, conds = a["rank"].tolist(), a["cond"].tolist()
    for t in range(eigs.shape[0]):
        eig, norms, mean = eigs[t], all_norms[t], int(means[t])
        omega, hz, growth = a["omega"][t], a["hz"][t], a["growth"][t]
        lines.append(
            f"  trial {t}: rank {ranks[t]}, condition number {conds[t]:.3g}, "
            f"mean mode {mean} (lambda = {eig[mean].real:.6f}{eig[mean].imag:+.6f}i)"
        )
        lead = leading_modes(eig, norms, mean, frames=frames)
        lines.append(
            f"    leading modes (|lambda|^(m-1) in [1/{PERSISTENCE_FACTOR:g}, "
            f"{PERSISTENCE_FACTOR:g}] over m = {frames} snapshots, norm >= {NORM_SHARE:.0%} of the "
            f"largest; at most 4): {len(lead)}"
        )
        for j in lead:
            real = "" if is_pair(eig[j]) else " (real)"
            if seconds:
                rate = f"omega {abs(omega[j]):.6g} rad/s = {abs(hz[j]):.6g} Hz, growth "
                rate += f"{growth[j]:+.3g} 1/s"
            else:  # another unit, or a dimensionless time (the simulated pipe's tau): no Hz
                per = "per unit time" if unit in DIMENSIONLESS else f"1/{unit}"
                rate = f"omega {abs(omega[j]):.6g} rad {per}, growth {growth[j]:+.3g} {per}"
            lines.append(
                f"    mode {j:>3}{real}: |lambda| {abs(eig[j]):.6f}, {rate}, norm {norms[j]:.4g}"
            )
    lines.append(f"wrote {out}; plot it with: hosejax plot {out}")
    print("\n".join(lines))


def _frames(a: dict) -> int | None:
    """The number of snapshots m of the analysis, for `leading_modes` (its source file's frames for
    an analysis made before it was recorded)."""
    import h5py

    if a.get("frames") is not None:
        return int(a["frames"])
    try:
        with h5py.File(a["source"], "r") as f:
            return int(f["xyz"].shape[1])
    except (OSError, KeyError):
        return None


def koopman_record(a: dict, settings, out: Path) -> dict:
    """The summary as JSON values: per trial its rank, condition number, mean mode and leading modes
    (eigenvalue, |lambda|, omega in rad/s, frequency in Hz, growth rate in 1/s, mode norm; for a time
    in another unit or dimensionless, `time_unit` says which and the keys are `omega`, `frequency`
    and `growth`, per unit time)."""
    from hosejax.cli.common import json_number
    from hosejax.koopman.results import leading_modes

    trials = []
    frames = _frames(a)
    unit = str(a.get("time_units", "s"))
    keys = ("omega_rad_s", "frequency_hz", "growth_per_s") if unit == "s" else (
        "omega", "frequency", "growth"
    )  # fmt: skip
    for t in range(a["eigenvalues"].shape[0]):
        eig, norms = a["eigenvalues"][t], a["mode_norms"][t]
        mean = int(a["mean_mode"][t])
        modes = [
            {
                "mode": int(j),
                "eigenvalue": [json_number(eig[j].real), json_number(eig[j].imag)],
                "abs": json_number(abs(eig[j])),
                keys[0]: json_number(abs(a["omega"][t][j])),
                keys[1]: json_number(abs(a["hz"][t][j])),
                keys[2]: json_number(a["growth"][t][j]),
                "norm": json_number(norms[j]),
            }
            for j in leading_modes(eig, norms, mean, frames=frames)
        ]
        trials.append(
            {
                "rank": int(a["rank"][t]),
                "cond": json_number(a["cond"][t]),
                "mean_mode": mean,
                "leading_modes": modes,
                "warnings": list(a["warnings"][t]),
            }
        )
    return {
        "kind": "koopman",
        "method": settings.method,
        "source": str(a["source"]),
        "dt": float(a["dt"]),
        "time_unit": unit,
        "path": str(out),
        "trials": trials,
    }
