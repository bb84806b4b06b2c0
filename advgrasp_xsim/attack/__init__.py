"""The physical adversarial attack: cage deformation with mean value coordinates, driven by simulated annealing.

Modules, in data-flow order: `cage` (the subdivided bounding-box cage), `mvc` (mean value coordinates),
`objective` (the ALC / AGS / AdvGrasp objectives and their cheap per-proposal evaluation), `annealing`
(one simulated-annealing cycle), `run` (the five-cycle driver and its result model).
"""
