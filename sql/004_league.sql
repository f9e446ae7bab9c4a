-- 004: a league of arenas on one PostgreSQL: every game and high score is tagged with the arena
-- that played it ([league] arena in its arena.toml; '' for an arena outside any league, which is
-- what every game before this migration becomes).
ALTER TABLE games ADD COLUMN arena text NOT NULL DEFAULT '' CHECK (char_length(arena) <= 64);
ALTER TABLE high_scores ADD COLUMN arena text NOT NULL DEFAULT '' CHECK (char_length(arena) <= 64);

CREATE INDEX high_scores_arena_board_idx ON high_scores (arena, players, score DESC);
