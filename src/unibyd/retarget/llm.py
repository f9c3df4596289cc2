"""Multimodal-LLM mapper, validator and judge for the retargeting loop (the paper's Gemini 2.5 Pro
pipeline), over any OpenAI-compatible chat-completions API (Gemini's OpenAI endpoint, OpenAI, vLLM
serving Qwen-VL, ...).

Each role sends the paper's prompt (`retarget.prompts`) followed by the structured context it asks
for (human keypoints and topology, robot links, joints and their types, the initial state, the
verdict history), and the judge attaches the four standard views as PNG data URLs. Replies must be
the paper's JSON; a malformed reply is asked again (`retries`) and then raises `LLMError` — the loop
never invents a verdict.

The client is `unibyd.chat.ChatClient` (configuration there).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence

import numpy as np

from unibyd.chat import ChatClient as ChatClient  # re-exported: the loop's client
from unibyd.chat import LLMError as LLMError
from unibyd.chat import parse_json_reply as parse_json_reply
from unibyd.hands.spec import HandModel
from unibyd.human.skeleton import KEYPOINT_NAMES, PARENTS
from unibyd.retarget.loop import LoopContext, Round, RuleValidator, Trial, Validation, Verdict
from unibyd.retarget.mapping import Mapping, MappingError, mapping_from_json
from unibyd.retarget.prompts import JUDGE_PROMPT, MAPPING_PROMPT, VALIDATION_PROMPT

# ----------------------------------------------------------------------------- context


def human_structure() -> str:
    lines = ["Human hand (MANO-21 keypoints, parent -> child):"]
    for k, name in enumerate(KEYPOINT_NAMES):
        parent = PARENTS[k]
        lines.append(f"  {name}" + (f"  (child of {KEYPOINT_NAMES[parent]})" if parent >= 0 else "  (root)"))
    return "\n".join(lines)


def robot_structure(hand: HandModel) -> str:
    m = hand.model
    lines = [f"Robot hand {hand.name} ({hand.side}); rigid bodies (parent -> child) and joints:"]
    for b in range(1, m.nbody):
        joints = [
            f"{m.joint(j).name} ({'prismatic' if int(m.jnt_type[j]) == 2 else 'revolute'}, "
            f"range {np.round(m.jnt_range[j], 3).tolist()})"
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])
            if not m.joint(j).name.startswith("wrist_")
        ]
        lines.append(f"  {m.body(b).name} (child of {m.body(m.body_parentid[b]).name}): {', '.join(joints) or 'fixed'}")
    morph = hand.morphology
    lines.append(
        "Fingers (role: links base -> tip): " + "; ".join(f"{f.role}: {' -> '.join(f.bodies)}" for f in morph.fingers)
    )
    lines.append(f"Actuated DoF: {morph.dof}; mimic couplings: {[(mj.follower, mj.leader) for mj in morph.mimic]}")
    sites = [m.site(i).name for i in range(m.nsite) if m.site(i).name.startswith(("tip_", "kp_"))]
    lines.append(f"Keypoint sites usable as mapping keys: {sites}")
    return "\n".join(lines)


def initial_state(context: LoopContext) -> str:
    demo = context.demo
    hand = demo.hand(context.side)  # type: ignore[arg-type]
    return (
        f"Task: {context.task}. Human fingers in contact while holding: {list(context.human_fingers_in_contact)}.\n"
        f"At t=0: human wrist position {np.round(hand.wrist_pos[0], 3).tolist()} m, orientation (w,x,y,z) "
        f"{np.round(hand.wrist_quat[0], 3).tolist()}; object position {np.round(demo.obj_pos[0], 3).tolist()} m, "
        f"orientation {np.round(demo.obj_quat[0], 3).tolist()}; object {demo.obj.name} ({demo.obj.kind})."
    )


def history_text(history: Sequence[Round]) -> str:
    if not history:
        return ""
    lines = ["Previous rounds (mapping -> outcome):"]
    for r in history:
        outcome = r.verdict.reasoning_summary if r.verdict else r.validation.reasoning_chain
        lines.append(f"  {r.mapping.to_json()} -> {outcome}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- roles


@dataclasses.dataclass
class LLMMapper:
    client: ChatClient

    def propose(self, hand: HandModel, context: LoopContext, history: Sequence[Round]) -> Mapping | None:
        text = "\n\n".join(
            x
            for x in (
                MAPPING_PROMPT,
                human_structure(),
                robot_structure(hand),
                initial_state(context),
                history_text(history),
            )
            if x
        )
        for _ in range(max(1, self.client.retries)):
            obj = self.client.ask_json(text, {})
            try:
                return mapping_from_json(hand, json.dumps(obj), note=f"llm round {len(history) + 1}")
            except MappingError as e:
                text += f"\n\nYour last mapping was rejected: {e}. Use only the names listed above."
        raise LLMError("the model's mappings kept naming unknown links or keypoints")


@dataclasses.dataclass
class LLMValidator:
    client: ChatClient

    def validate(self, mapping: Mapping, hand: HandModel, context: LoopContext, first: Trial | None) -> Validation:
        """Before retargeting: the rule checks (a mapping that breaks them can never be solved), then
        the model's three-stage check; after the first-grasp-frame solve: its measured feasibility."""
        rules = RuleValidator()
        if first is not None:
            return rules.validate(mapping, hand, context, first)
        ruled = rules.validate(mapping, hand, context, None)
        if ruled.verdict != "GO":
            return ruled
        text = "\n\n".join(
            (
                VALIDATION_PROMPT,
                "Mapping under validation:\n" + mapping.to_json(),
                robot_structure(hand),
                initial_state(context),
            )
        )
        obj = self.client.ask_json(
            text,
            {"verdict": {"GO", "REGENERATE"}, "failed_check_type": {"None", "Kinematic", "Geometric", "Feasibility"}},
        )
        return Validation(obj["verdict"], str(obj.get("reasoning_chain", "")), obj["failed_check_type"])


@dataclasses.dataclass
class LLMJudge:
    client: ChatClient
    wants_views: bool = True

    def judge(self, trial: Trial, hand: HandModel, context: LoopContext) -> Verdict:
        if not trial.views:
            raise LLMError("the judge needs the four rendered views of the retargeted pose")
        text = "\n\n".join(
            (JUDGE_PROMPT, robot_structure(hand), initial_state(context), "Mapping used:\n" + trial.mapping.to_json())
        )
        images = [(name.capitalize(), trial.views[name]) for name in ("front", "back", "left", "right")]
        obj = self.client.ask_json(text, {"verdict": {"ACCEPT", "REGENERATE"}, "failed_criteria": None}, images)
        failed = obj["failed_criteria"]
        failed = tuple(str(x) for x in failed) if isinstance(failed, list) else (str(failed),)
        return Verdict(obj["verdict"], failed, str(obj.get("reasoning_summary", "")))


def llm_roles(client: ChatClient):
    """`LoopRoles` with the model as mapper, validator (before retargeting) and judge."""
    from unibyd.retarget.pipeline import LoopRoles

    return LoopRoles(LLMMapper(client), LLMValidator(client), LLMJudge(client))
