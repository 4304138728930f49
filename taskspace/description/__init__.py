"""The arm's description: URDF loading and checks, example robots, the paper's two-link
template, link errors, URDF export and Denavit-Hartenberg tables."""
