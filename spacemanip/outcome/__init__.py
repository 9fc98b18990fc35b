"""What a run gives: its records, its result (and the files it is saved in), its metrics and the paper's verdict."""
