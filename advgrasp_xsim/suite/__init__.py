"""The AdvGrasp-20 grasp suite: grasp samplers, gripper collision checks, the lift filter and the suite file."""
