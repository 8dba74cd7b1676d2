# The paper's particle filter (Sharif et al., !ParticleFilter) with its one
# change that pays: curve fits over T = 10 measurements instead of the paper's
# T = 20, and Q = 2 mixture instants instead of 5. Every other value is the
# faithful default (systems/prosthesis/particle_filter_core.py), spelled out.
#
#   intentsim evaluate prosthesis --estimator pf --config models/prosthesis_pf_tuned.yaml \
#       --dataset D.npz --warmup 25
#
# Chosen on training subjects only: subjects 0-7 of the paper-world protocol
# (`intentsim dataset prosthesis`, seed 0), the paper's protocol (moving average
# of 10, first 25 frames excluded), one factor at a time from the defaults (T,
# Q, Σ_r, θ, ε_r, Σ, N, M, prior margin); only T moved the score. The numbers,
# each beside the command that prints it today, are in docs/pf_tuning.md
# ("The tuned configuration").
#
# Why T matters (the diagnosis, in docs/pf_tuning.md): a line/parabola fitted to
# the last 20 moving-averaged positions (0.67 s of fit + 0.15 s of filter lag)
# extrapolates where the hand was heading half a second ago; reaches bow
# sideways and lift, so the extrapolation is biased until late in the reach.
# The tracker configuration is the scenario default (a replayed dataset
# bypasses it anyway).
scene: prosthesis_scene.yaml
seed: 0
source: !ReachingHuman {}
prefilter: !MovingAverage {window: 10}
estimator: !ParticleFilter
  num_particles: 100
  iterations: 10
  decay: 0.99
  fit_points: 10
  mixture_instants: 2
  transition_std: [0.03, 0.03, 0.2]
  motion_gain: 1.0
  trajectory_std: [0.08, 0.08]
  trajectory_epsilon: 0.05
  regime_threshold: 0.03
  proximity_gain: 1111.0
  proximity_epsilon: 0.05
  time_to_arrive_std: 0.4
  time_to_arrive_epsilon: 0.05
  arrival_depth: 0.045
  item_std: [0.05, 0.05]
  probability_temperature: 1.0
  prior_margin: 0.15
  max_time_to_arrive: 3.5
  state_min: []
  state_max: []
meshcat: false
