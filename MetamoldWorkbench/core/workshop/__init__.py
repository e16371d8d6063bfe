"""What the bench needs beyond the paper: materials, the printer's bed, the casting
sheet, and batches of models."""
