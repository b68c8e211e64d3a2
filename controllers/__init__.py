"""Controllers: behaviours, the transport task, the Q(λ) learner and the communication
strategies. Imports only hal."""
