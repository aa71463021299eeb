"""The gravity-free SvEA example of Sec. V-A, the cells of the Fig. 8/9 maps: its
parameters, and how long a growth-rate verdict needs to look."""

from __future__ import annotations

from dataclasses import dataclass

MIN_WINDOWS = 8   # envelope windows a growth-rate verdict needs


@dataclass(frozen=True)
class Example:
    """The gravity-free SvEA example of Sec. V-A (K_j, sigma and K_e vary per cell)."""

    M: float = 1.0
    D_l: float = 0.01
    B: float = 1.62
    D_j: float = 10.0
    K_p: float = 100.0
    K_d: float = 20.0
    q_d: float = 0.1
    law: str = "svea_tc_df"
