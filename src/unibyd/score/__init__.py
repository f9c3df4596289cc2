"""The Adaptation Score (AS): a rollout as four sequential frames, scored 0-10 by a multimodal model
(asked 10 times with the paper's prompt) and by human volunteers on a local rating page; AS is the
mean of all those scores, and missing when there are none."""
