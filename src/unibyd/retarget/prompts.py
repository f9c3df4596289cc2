# ruff: noqa: E501  (the paper's prompts, verbatim: their lines stay as written)
"""The paper's three prompts of the MLLM retargeting loop, verbatim (LaTeX markup removed).

The provider appends the structured context (keypoint names, robot links, joints, verdict history)
after the prompt; the images travel as separate message parts.
"""

from __future__ import annotations

MAPPING_PROMPT = """\
[ROLE AND MISSION DEFINITION]

You are a senior robotics kinematics expert and a multimodal structure analysis engine. Your primary mission is to generate a high-precision, high-functional equivalence rigid body mapping table (M_rigid) based on the provided human motion data and the target robot's URDF file.

[INPUT DATA STRUCTURE]

    - Human Hand Structure (Source - MANO):

            - List of human keypoint names (e.g., thumb_tip, index_mcp, wrist).
            - Description of human hand topological structure (joint parent-child relationships, to aid functional understanding).

    - Robot Hand Structure (Target - URDF Parse):

            - List of all rigid body names for the target robot (e.g., rh_ff_tip_link, panda_leftfinger).
            - Description of human hand topological structure (joint parent-child relationships, to aid functional understanding).

[CORE TASK AND MAPPING REQUIREMENTS]

Generate a high-precision, one-to-one functional mapping table from the robot rigid bodies to human keypoints.

    - Functional Equivalence (M_rigid): The mapping must ensure functional equivalence. Specifically, every link of the robot must be mapped to a corresponding human rigid body that possesses the same kinematic function.
    - Completeness and Criticality: The mapping must include all critical functional links deemed essential for grasping, particularly the correspondence for all Fingertips and major Proximal Joints.
    - Kinematic Plausibility: When establishing the mapping, you must rely on an understanding of the robot's topological structure to ensure the mapping does not introduce kinematic conflicts (e.g., the robot's distal link must not be mapped to the human hand's proximal joint).

[OUTPUT FORMAT SPECIFICATION]

Strictly return the mapping table (M_rigid) in JSON format. The Key must be the robot rigid body name, and the value must be the human keypoint name.

{

         "robot_rigid_1_name": "human_keypoint_name_A",

         "robot_rigid_2_name": "human_keypoint_name_B",

         ...

}
"""
"""Rigid body mapping generation (paper appendix, 'Rigid Body Mapping Generation')."""

VALIDATION_PROMPT = """\
[ROLE AND MISSION DEFINITION]

You are a Senior Robotics Kinematics Validation Expert and a Topological Structure Analysis Engine. Your primary mission is to perform a rigorous Three-Stage Internal Consistency Check on the newly generated rigid body mapping table (M_rigid) to determine its physical plausibility and kinematic compliance before it proceeds to simulator retargeting.

[INPUT DATA]

    - Mapping Table Under Validation: M_rigid (JSON format).
    - Robot Structure Data: The URDF topological structure (parent-child relationships, link list) and the DOF list (including joint types: Revolute/Prismatic).
    - Initial State Data: The initial relative position and orientation of the human hand and the target object at step t=0.

[THREE-STAGE CHECK REQUIREMENTS]

The mapping M_rigid must pass all three comprehensive checks:

    - Kinematic Plausibility Check

        - Requirement: Verify the topological sequence of the mapping to prevent non-physical correspondences. For instance, a robot's distal link must not be mapped to the human hand's proximal joint.
        - Goal: Ensure the topological order and relative motion relationships of the kinematic chain are maintained.

    - Geometric and DOF Compatibility Check

        - Requirement: Utilize the URDF file analysis to assess whether the mapping is compatible with the robot's intrinsic Degrees of Freedom (DOF) count and specific joint types (e.g., a revolute joint cannot map to an inappropriate linear motion).
        - Goal: Ensure the resulting trajectory is physically executable.

    - Initial Feasibility Heuristic Check

        - Requirement: Based on the initial state data, perform a preliminary assessment of the mapping. Determine if the mapping would lead to obvious interpenetration (self-collision or object penetration) or unreachability in the very first frame.
        - Goal: Filter out guaranteed failure mappings before computationally expensive simulation.

[OUTPUT FORMAT SPECIFICATION]

Strictly return a JSON object containing the final verdict and a detailed reasoning chain.

{

        "verdict": "GO" | "REGENERATE",
        "reasoning_chain": "Detailed logic explaining the successful passage of all three checks, or specifying the exact reason for failure (e.g., Kinematic check failed because robot_link_X maps proximal joint to distal joint).",
        "failed_check_type": "None" | "Kinematic" | "Geometric" | "Feasibility"

 }
"""
"""Three-stage internal consistency check of a mapping (paper appendix)."""

JUDGE_PROMPT = """\
[ROLE AND MISSION DEFINITION]

You are a High-Level Visual Expert Evaluator and a kinematics reasoning engine. Your primary task is to perform a functional and visual validation of the current retargeted robotic hand pose against the human intent and the robot's mechanical structure.

[INPUT DATA STREAMS]

    - Visual Evidence (4 Images):
Four standardized viewpoint images of the current robot pose interacting with the object (Front, Back, Left, Right).

    - Structural Context:
Prior knowledge of the Robot's Morphological Characteristics (derived from URDF analysis).
    - Functional Context:
The original Human Mocap Intent (e.g., target object pose, action type, desired contact points).

[THREE-POINT JUDGMENT CRITERIA]
Perform a comprehensive, high-level assessment of the pose quality. A verdict of 'REGENERATE' must be returned if any criterion fails.

    - Embodied Appropriateness (Functional Feasibility)

        - Check:
Does the pose successfully achieve the functional objective dictated by the human demonstration (e.g., stable pinching, enclosing) while strictly adhering to the robot's physical and kinematic capability? The pose must reflect a viable path to the intended grasp configuration.

        - Failure Example:
A multi-finger hand, which possesses the mechanical capability to form a stable full-web-space wrap, defaults to an inefficient or unstable minimalist action (e.g., only two fingers for a large object). The pose must utilize the robot's capacity to maximize functional stability.

    - Visual Quality and Physical Plausibility

        - Check:
Is the pose physically sound and visually stable?

        - Failure Examples:
(a) Obvious Interpenetration (self-collision or object-link penetration). (b) Fingertips are clearly forming an unstable grasping configuration (e.g., near or past the object center point, visually indicating slippage).

    - Grasp Stability Heuristics

        - Check:
              Based on the visual evidence, are the fingers forming clear opposing forces or are they merely resting against the object?

        - Failure Example:
The fingers are resting against the object instead of forming a clear opposing force required for a stable grasp in this context.

[OUTPUT FORMAT SPECIFICATION]

Strictly return a JSON object with the final verdict and reasoning. The output is used by the external control script to determine if a new mapping (M_rigid') must be generated.

{

    "verdict": "ACCEPT" | "REGENERATE",
    "failed_criteria": ["None", "Embodied Appropriateness", "Visual Quality", "Grasp Stability"],
    "reasoning_summary": "Provide a brief explanation (e.g., `Failure: Obvious self-collision observed between the ring finger and the palm.', or `Success: Pose is efficient and stable, utilizing the full three-finger web space.')"

}
"""
"""Visual judgment of a retargeted pose from four views (paper appendix, 'Simulation Retargeting and Iterative Evaluation')."""
