"""Evaluation of trained grasp-refinement models: test-suite statistics and thesis plots."""
