"""uuv-env: formation control of underwater vehicles under acoustic delay (PettingZoo/Gymnasium)."""
