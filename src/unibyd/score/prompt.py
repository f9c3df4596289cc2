# ruff: noqa: E501  (the paper's prompt, verbatim: its lines stay as written)
"""The paper's AS prompt (appendix "Details of AS Computation"), verbatim; LaTeX lists written as
numbered items and bullets."""

AS_PROMPT = """[TASK]

You are an expert in dexterous robotic manipulation and embodiment adaptation. You are given four sequential images showing the manipulation process of a robotic hand performing a specific task. The robotic hand may have different morphologies (e.g., two-finger, three-finger, or five-finger).

Your goal is to carefully analyze the manipulation strategy shown in the images and assess how well the operation method fits the hardware characteristics of the robotic hand.

[EVALUATION FOCUS]

1. Embodiment Adaptation (Hardware Compatibility):
   - Does the manipulation strategy fully leverage the mechanical structure, degrees of freedom, and motion range of this robotic hand?
   - Are the contact patterns, grasp poses, and motion trajectories appropriate for this specific morphology?
   - Is the control strategy (e.g., parallel pinch, rolling, regrasping, finger coordination) mechanically feasible and efficient for this hardware?

2. Manipulation Quality (Effectiveness & Naturalness):
   - Is the manipulation stable, efficient, and smooth across the sequence?
   - Does the sequence demonstrate coordinated control and realistic grasp transitions?
   - Are there unnecessary or suboptimal motions that reduce effectiveness?

[SCORING]

Give a single numerical score from 0 to 10, where:

- 0-2: The manipulation strategy is unsuitable for this hardware and performs poorly.
- 3-5: The manipulation is partially feasible but inefficient or poorly adapted.
- 6-8: The manipulation fits the hardware well and is mostly effective.
- 9-10: The manipulation is excellently adapted to the hardware, showing highly efficient, natural, and optimal control.

[OUTPUT FORMAT]
Score: X/10
Explanation: [Brief, objective
reasoning focusing on
adaptation and quality]"""
