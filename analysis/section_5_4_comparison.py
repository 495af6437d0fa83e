"""Section 5.4 of the thesis: PID vs backstepping vs sliding mode.

Run:  python analysis/section_5_4_comparison.py [--quick]

The study's section 5.4 (:func:`quadctl.thesis.study.section_comparison`):
the same scenarios for the three controllers, with ideal actuators and with
realistic rotor-speed limits (thrust-to-weight 2), to test the thesis's claim
that PID fails outside the linear region (55 degrees).  Without ``--quick``
the laws also fly the exact rigid-body dynamics.
"""

import argparse

import matplotlib.pyplot as plt

from quadctl.thesis.study import StudyConfig, section_comparison

parser = argparse.ArgumentParser()
parser.add_argument("--quick", action="store_true", help="skip the exact-dynamics runs")
args = parser.parse_args()

section = section_comparison(StudyConfig.make(quick=args.quick), progress=True)
print(section.tables["comparison"].to_markdown())
print("\nPID (Table 5.5 APSO gains) at 55 degrees:")
for actuators, status in section.pid_55.items():
    print(f"  {actuators:>22}: {status}")
plt.show()  # the responses (section.figures)
