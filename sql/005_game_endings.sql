-- 005: how a game ended, and which browsers may still give it its nickname after a restart.

-- 'finished': every player was out; 'shutdown': the server stopped while it ran.
ALTER TABLE games ADD COLUMN ended_by text NOT NULL DEFAULT 'finished'
    CHECK (ended_by IN ('finished', 'shutdown'));

-- The SHA-256 of each player's seat token (the secret in that browser's session cookie): the
-- session that finished a game may register its nickname, also once the server has restarted.
CREATE TABLE game_sessions (
    token_hash bytea PRIMARY KEY CHECK (octet_length(token_hash) = 32),
    game_id    uuid  NOT NULL REFERENCES games (id) ON DELETE CASCADE
);

CREATE INDEX game_sessions_game_idx ON game_sessions (game_id);
