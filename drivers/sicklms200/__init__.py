"""SICK LMS200 laser range finder (Player's ``sicklms200``): ``protocol`` (pure telegrams),
``driver`` (:class:`~drivers.sicklms200.driver.SickLms200Driver`, provides ``laser``) and
``fake`` (:class:`~drivers.sicklms200.fake.FakeSickLms200`, a device on a pty or TCP port)."""
