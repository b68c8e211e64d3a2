"""The fleet bus on Eclipse Zenoh: authenticated envelopes (:mod:`.envelope`), a session per
process (:mod:`.bus`) and the ``comms`` device of real robots (:mod:`.driver`)."""
