-- 001: finished games (the seed's "Statistics" table) and the high-score board.

CREATE TABLE games (
    id             uuid        PRIMARY KEY,
    started_at     timestamptz NOT NULL,
    ended_at       timestamptz NOT NULL,
    players        smallint    NOT NULL CHECK (players BETWEEN 1 AND 10),
    rounds_reached integer     NOT NULL CHECK (rounds_reached >= 0),
    score          integer     NOT NULL CHECK (score >= 0),
    robots         text[]      NOT NULL DEFAULT '{}',
    CONSTRAINT games_ended_after_started CHECK (ended_at >= started_at)
);

-- Statistics are asked per player count.
CREATE INDEX games_players_idx ON games (players);

-- One entry per game (game_id is unique), so replaying an outbox entry cannot add a second one.
CREATE TABLE high_scores (
    id         bigserial   PRIMARY KEY,
    game_id    uuid        NOT NULL UNIQUE REFERENCES games (id) ON DELETE CASCADE,
    nickname   text        NOT NULL
        CHECK (char_length(nickname) BETWEEN 1 AND 24
               AND nickname = btrim(nickname)
               AND nickname !~ '[[:cntrl:]]'),
    score      integer     NOT NULL CHECK (score >= 0),
    players    smallint    NOT NULL CHECK (players BETWEEN 1 AND 10),
    created_at timestamptz NOT NULL DEFAULT now()
);

-- "Top N for a player count" (all time, or since a moment) reads this index in order.
CREATE INDEX high_scores_top_idx ON high_scores (players, score DESC, created_at);
