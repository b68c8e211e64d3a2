"""ACTS colour tracker (Player's ``acts``): ``protocol`` (pure packets, 1.0 and 1.2/2.0),
``driver`` (:class:`~drivers.acts.driver.ActsDriver`, provides ``blobfinder``) and ``fake``
(:class:`~drivers.acts.fake.FakeActsServer`, a TCP server on 127.0.0.1)."""
