"""Section 5.1 of the thesis: PID control of roll, pitch, yaw and altitude.

Run:  python analysis/section_5_1_pid.py [--quick]

The study's section 5.1 (:func:`quadctl.thesis.study.section_pid`):

1. which reading of the thesis's PID (gravity compensation) is closest to
   Tables 5.1-5.4, with the three gain sets of Table 5.5 on the 15-degree
   scenario,
2. quadctl's own PSO and APSO tunings of the twelve gains (eq 5.1 cost),
3. the mass-uncertainty runs at 650, 600 and 550 g (Figures 5.5-5.8),
4. eqs 4.7-4.10 exactly as printed (positive feedback), which diverge.
"""

import argparse

import matplotlib.pyplot as plt

from quadctl.thesis.study import StudyConfig, section_pid

parser = argparse.ArgumentParser()
parser.add_argument("--quick", action="store_true", help="small tuning budget")
parser.add_argument("--seed", type=int, default=2019)
args = parser.parse_args()

pid = section_pid(StudyConfig.make(quick=args.quick, seed=args.seed), progress=True)

print(f"PID reading: {pid.reading} (ranking: the 'pid readings' table below)")
for res in pid.tunings.values():
    print(res)
for name, table in pid.tables.items():
    print()
    print(table.to_markdown())
print("\neq 5.1 cost per gain set:", {k: round(v, 5) for k, v in pid.costs.items()})
print("unstable with a lighter plant:", pid.findings["pid_mass_unstable"] or "none")

plt.show()  # Figures 5.1-5.8 and the tuning convergence (pid.figures)
