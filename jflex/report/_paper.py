"""The paper's printed values (Tables I–IV and Section VI), for side-by-side reports and tests."""

from ..simulation._metrics import table4_names

TABLE1 = {"cart_mass": 1.0, "link_masses": [0.05, 0.05], "link_lengths": [1.0, 1.0],
          "joint_stiffness": [5.0, 500.0]}

TABLE2_K = [10.0, -1.29, -0.43, 4.80, 0.02, -0.01]
SECTION6_K = [10.0, -1.2922, -0.4276, 4.8004, 0.0176, -0.0148]  # docs/paper-notes.md, printed to 4 digits
OBSERVER_L = [-19.49, 193.59, 184.0, -10721.42, 36914.31]
OPEN_LOOP_EIGS = [0, 0, 5.886j, -5.886j, 638.925j, -638.925j]
CLOSED_LOOP_EIGS = [-2.133 + 2.138j, -2.133 - 2.138j, -0.213 + 5.872j, -0.213 - 5.872j,
                    -0.007 + 638.925j, -0.007 - 638.925j]

# Table III: (amplitudes, times) of the ZVD shaper on each closed-loop mode
TABLE3 = [
    ([0.9183, 0.0799, 0.0017], [0.0, 1.4694, 2.9387]),
    ([0.2792, 0.4984, 0.2224], [0.0, 0.5350, 1.0701]),
    ([0.250, 0.500, 0.250], [0.0, 0.0049, 0.0098]),
]

TABLE4_KEYS = table4_names(2)
TABLE4 = {
    "unshaped":   [1.0614, 13.0915, 0.0429, 1.3069, 1.1555, 0.0616, 10.00],
    "one_mode":   [1.0112, 12.030, 0.0393, 1.2002, 1.0613, 0.0585, 8.9206],
    "two_mode":   [1.0000, 2.488, 0.0086, 0.7903, 0.2349, 0.0148, 4.3165],
    "three_mode": [1.0000, 2.488, 0.0078, 0.7901, 0.2272, 0.0089, 4.1920],
}
TABLE4_CASES = ["unshaped", "one_mode", "two_mode", "three_mode"]
