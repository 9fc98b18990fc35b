"""One run: a case prepared and checked, the controller, the compiled loop (``native/``), its events and progress."""
