"""``posture`` (paper §5, eq. 26's drift-free term): the cost ½ q̇ᵀq̇ + ρᵀq̇ with ρ = ι (q − q₀).

    H = I,   ρ = ι (q − q₀),   Ḣ = 0,   ρ̇ = ι q̇

ι = ``iota`` (§5: 1) is the task's weight; ι = 0 leaves the minimum-velocity cost ½‖q̇‖². It is the
drift-free (repetitive-motion) term of the ZNN literature: it pulls the joints back to q₀. Compiled
in ``robots.kinematic_qp._assemble``.
"""

NAME = "posture"
