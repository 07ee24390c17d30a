"""The grasp-refinement environment: cases, samplers and (later) the stage machine."""
