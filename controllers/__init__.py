"""Controllers: behaviours, the transport task, the Q(λ) learner and the communication
strategies. Imports only hal.

The paper's controller (Dahl, Matarić & Sukhatme 2002), registered as ``transport``:

* :mod:`controllers.transport` — the task and the tick (``make_transport`` is the factory);
* :mod:`controllers.params` — every option, validated (the paper's defaults);
* :mod:`controllers.learner` — naive Q(λ), accumulating traces, Boltzmann softmax;
* :mod:`controllers.state` — the 5-bit input state from fiducial and blobfinder samples;
* :mod:`controllers.navigation` — pose estimation, laser obstacle avoidance, the three
  movement behaviours (stop, wall-follow, direct approach);
* :mod:`controllers.strategies` and :mod:`controllers.messages` — expressed behaviour
  evaluation and imitation, and their versioned, struct-packed messages.
"""
