"""Section 5.3 of the thesis: sliding-mode control.

Run:  python analysis/section_5_3_smc.py [--quick]

The law u = g^-1 (y_d'' + c e' + k1 sw(s) + k2 s - f) of eqs 4.41-4.54 is
derived per channel from the symbolic model (g = dy''/du, f = y''|u=0).  The
study's section 5.3 (:func:`quadctl.thesis.study.section_smc`) runs Table
5.15's gains and quadctl's APSO tuning on the thesis's scenarios.  Switching
by sign (the thesis) chatters in a digital implementation; a boundary layer
removes it.
"""

import argparse

import matplotlib.pyplot as plt
import numpy as np

import quadctl as qc
from quadctl.thesis import study_scenario
from quadctl.thesis.study import StudyConfig, section_smc

parser = argparse.ArgumentParser()
parser.add_argument("--quick", action="store_true", help="small tuning budget")
args = parser.parse_args()

section = section_smc(StudyConfig.make(quick=args.quick), progress=True)
for table in section.tables.values():
    print(table.to_markdown(), "\n")

# beyond the tables: chattering of a digital controller at 1 kHz (sample and
# hold), sign vs boundary layer
model = qc.QuadrotorModel(ideal_actuators=True)
held = study_scenario(55).replace(sample_and_hold=True)
for sw in ("sign", "saturation"):
    r = qc.simulate(model, qc.SlidingMode(switching=sw), held, label=sw)
    tv = np.abs(np.diff(r.u, axis=0)).sum(axis=0)
    print(f"{sw:>10}: total variation of U1..U4 = {np.array2string(tv, precision=3)}")
plt.show()  # Figures 5.21-5.32 (section.figures)
