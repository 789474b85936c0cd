"""The paper's tables: the object-data rows (Tables A1, A2 without egocentric input), the
linear, physical and people rows, the egocentric tables (Table II, A2) and the ablation table."""
