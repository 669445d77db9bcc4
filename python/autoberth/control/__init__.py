"""Control: the receding-horizon controller, its problem builder and its supervisor."""
