"""Navigation (issue 14): gaits that follow one another through a base shape (`_family`),
the small-amplitude stroke for a wanted motion and its exact match (`_stroke`), a library of
primitives and the turn-swim-turn baseline (`_library`), open-loop planning (`_plan`),
feedback under noise and model mismatch (`_feedback`)."""
