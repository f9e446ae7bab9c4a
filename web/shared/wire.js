// The objects the server sends the pages, as JSDoc types for `tsc --checkJs` (web/tsconfig.json):
// a page that reads a field the server does not send fails `make lint`. Each typedef names the
// Python that makes the object; tests/test_wire_types.py holds their properties to what it sends.
// Types only: importing this module (`import('../shared/wire.js').GameSnapshot`) loads nothing.

/**
 * A pose as the game sends it: [x, y, yaw] in metres and radians (mm and mrad steps).
 * @typedef {[number, number, number]} PoseTriple
 */

/**
 * A player's row of a snapshot (arena/game/snapshot.py `_player`).
 * @typedef {object} SnapshotPlayer
 * @property {string} id
 * @property {string} robot
 * @property {number} lives
 * @property {boolean} alive
 * @property {number} kills
 * @property {number} score
 * @property {boolean} ready
 * @property {string | null} out why the player is out, null while in the game
 * @property {string | null} frozen why the player is frozen
 * @property {boolean} away
 * @property {boolean} invulnerable
 * @property {boolean} rapid_fire
 * @property {PoseTriple | null} pose
 * @property {number | null} pose_t the server time the pose is for
 * @property {number | null} seen_t the capture time of the newest camera frame in it
 */

/**
 * The zombies as columns (indices into GameWorld's zombie_kinds and zombie_states).
 * @typedef {object} ZombieColumns
 * @property {number[]} id
 * @property {number[]} kind
 * @property {number[]} state
 * @property {number[]} x
 * @property {number[]} y
 * @property {number[]} heading
 * @property {number[]} phase
 * @property {number[]} hp
 */

/**
 * The bullets as columns.
 * @typedef {object} BulletColumns
 * @property {number[]} id
 * @property {number[]} x
 * @property {number[]} y
 * @property {number[]} heading
 */

/**
 * @typedef {object} Pickup
 * @property {number} id
 * @property {string} kind
 * @property {number} x
 * @property {number} y
 * @property {number} ttl_s
 */

/**
 * `/game`'s and `/operator`'s `snapshot`: everything that changes, each tick (arena/game/snapshot.py
 * `snapshot`).
 * @typedef {object} GameSnapshot
 * @property {number} t game time, seconds
 * @property {number} tick
 * @property {string} game_id
 * @property {'lobby' | 'countdown' | 'running' | 'over'} state
 * @property {number} round
 * @property {number} score
 * @property {number | null} countdown_s
 * @property {number | null} next_round_s
 * @property {SnapshotPlayer[]} players
 * @property {ZombieColumns} zombies
 * @property {BulletColumns} bullets
 * @property {Pickup[]} pickups
 */

/**
 * `GET /api/game` and a frame's `summary` (arena/game/snapshot.py `api_game`).
 * @typedef {object} GameSummary
 * @property {'lobby' | 'countdown' | 'running' | 'over'} state
 * @property {number} round
 * @property {number} score
 * @property {{robot: string, lives: number, alive: boolean, kills: number}[]} players
 * @property {number} zombies
 * @property {string} game_id
 */

/**
 * A virtual obstacle: a box (`size` [x, y]) or a cylinder (`size` its diameter).
 * @typedef {object} WorldObstacle
 * @property {'box' | 'cylinder'} type
 * @property {[number, number]} position
 * @property {number | [number, number]} size
 * @property {number} height
 */

/**
 * `/game`'s `world`: the static part, once on join (arena/game/snapshot.py `world_snapshot`).
 * @typedef {object} GameWorld
 * @property {{x_min: number, y_min: number, x_max: number, y_max: number}} bounds
 * @property {WorldObstacle[]} obstacles
 * @property {{name: string, radius: number, speed: number, hp: number}[]} zombie_kinds
 * @property {string[]} zombie_states
 * @property {number} robot_radius
 * @property {number} pickup_radius
 * @property {number} lives
 * @property {number} tick_hz
 */

/**
 * One game event of `/game`'s and `/operator`'s `events` (arena/game/events.py): `type` says which,
 * and it carries that event's fields.
 * @typedef {object} GameEvent
 * @property {string} type
 * @property {string} [player]
 * @property {string} [robot]
 * @property {string} [reason]
 * @property {string} [game_id]
 * @property {string} [kind]
 * @property {number} [seconds]
 * @property {number} [score]
 * @property {number} [rounds_reached]
 * @property {number} [duration_s]
 * @property {string[]} [players]
 * @property {string[]} [robots]
 * @property {number[]} [kills]
 * @property {number} [left]
 * @property {number} [right]
 * @property {number} [pickup]
 * @property {number} [x]
 * @property {number} [y]
 * @property {number} [grace_s]
 * @property {number} [lives]
 * @property {number} [direction]
 * @property {number} [zombie]
 * @property {number} [round]
 * @property {number} [pause_s]
 * @property {number} [zombies]
 * @property {number} [bullet]
 * @property {number} [heading]
 * @property {number} [hp]
 * @property {number} [points]
 * @property {string} [register] a game_over's link to the register page
 */

/**
 * `/game`'s `pose`: the player's own robot, as soon as it is tracked (arena/hub/game_push.py
 * `pose_message`).
 * @typedef {object} PoseMessage
 * @property {string} robot
 * @property {PoseTriple | null} pose
 * @property {number | null} pose_t
 * @property {number | null} seen_t
 * @property {'camera' | 'odometry' | 'fused'} source
 */

/**
 * A tracked pose as `/state` and `/operator` send it (arena/model/types.py `RobotPose`).
 * @typedef {object} TrackedPose
 * @property {string} robot
 * @property {number} marker_id
 * @property {{x: number, y: number, yaw: number}} pose
 * @property {number} t server monotonic seconds
 * @property {'camera' | 'odometry' | 'fused'} source
 * @property {boolean} stale
 * @property {number | null} seen_t
 */

/**
 * A robot's link (arena/robots/state.py `LinkState`).
 * @typedef {object} LinkState
 * @property {string} robot
 * @property {boolean} connected
 * @property {number | null} port
 * @property {number | null} last_seen
 * @property {number | null} rtt_ms
 * @property {number} messages
 * @property {number} errors
 * @property {number | null} battery
 * @property {number} connects
 * @property {number | null} clock_offset_s
 */

/**
 * A camera's statistics (arena/vision/pipeline.py `CameraStats`).
 * @typedef {object} CameraStats
 * @property {string} camera
 * @property {string} status
 * @property {string} detail
 * @property {string} source_status
 * @property {number} fps
 * @property {number} decode_ms
 * @property {number} detect_ms
 * @property {number} locate_ms
 * @property {number} latency_ms
 * @property {number} frames
 * @property {number} dropped_frames
 * @property {number} markers_seen
 * @property {boolean} origin_locked
 * @property {number} reconnects
 * @property {number} errors
 * @property {number} bad_frames frames that were no usable image
 * @property {number} bad_parts stream parts dropped before decoding
 * @property {string} frame the world frame: origin_marker, corner_markers or camera
 * @property {[number, number, number, number] | null} footprint_m with the camera frame: the floor
 *   rectangle it sees whole
 * @property {[number, number][] | null} view_m once locked: the floor polygon it sees (world x, y
 *   in metres), its image's border laid on the floor
 * @property {Placement | null} [placement] once locked: the markers that placed it
 */

/**
 * What placed a camera at its last lock (arena/vision/pipeline.py `Placement`).
 * @typedef {object} Placement
 * @property {number[]} markers the floor markers its PnP used (the frame's and the mapped ones)
 * @property {number[]} map_markers the mapped ones among them
 * @property {number[]} left_out seen but left out: not where the floor map has them (moved)
 * @property {number} reprojection_px RMS reprojection error of the markers used
 */

/**
 * `/state`'s `snapshot` on connect and each `diff` after (arena/hub/broadcaster.py): the rows
 * that changed, by topic.
 * @typedef {object} StateUpdate
 * @property {TrackedPose[]} [poses]
 * @property {CameraStats[]} [camera_stats]
 * @property {LinkState[]} [link_state]
 */

/**
 * A seat as the operator sees it (arena/hub/game_push.py `seat_row`).
 * @typedef {object} SeatRow
 * @property {string} player
 * @property {string} robot
 * @property {boolean} connected
 * @property {string} address the client address
 * @property {number} since when it was claimed, Unix seconds
 * @property {boolean} ready
 */

/**
 * `/operator`'s `game` each tick, and the parts of its `snapshot` on connect (arena/hub/game_push.py
 * `operator_snapshot`); `world` comes on its own too.
 * @typedef {object} OperatorGame
 * @property {GameSnapshot | null} [snapshot]
 * @property {GameSummary | null} [summary]
 * @property {SeatRow[]} [seats]
 * @property {GameWorld | null} [world]
 * @property {LinkState[]} [links]
 * @property {TrackedPose[]} [poses]
 * @property {CameraStats[]} [cameras]
 * @property {Object<string, object | null>} [robot_cameras]
 */

/**
 * A stored high score (arena/store/models.py `HighScore`).
 * @typedef {object} HighScore
 * @property {number} id
 * @property {string} game_id
 * @property {string} nickname
 * @property {number} score
 * @property {number} players
 * @property {string} created_at ISO 8601
 * @property {string} arena the arena that played it, in a league ('' otherwise)
 */

/**
 * The statistics under the kiosk's boards (arena/store/models.py `Statistics`).
 * @typedef {object} Statistics
 * @property {number | null} players
 * @property {number} games_played
 * @property {number | null} average_round
 * @property {number | null} highest_round
 * @property {number | null} average_score
 * @property {number | null} highest_score
 * @property {number} round_one_games games that never left round 1, not in the figures above
 */

/**
 * `/kiosk`'s `scores`: the boards by player count, or why there are none (arena/hub/game_push.py
 * `boards`).
 * @typedef {object} KioskScores
 * @property {Object<string, {all: HighScore[], today: HighScore[]}>} [boards]
 * @property {Statistics} [statistics]
 * @property {string} [arena] this arena's name, in a league
 * @property {{boards: Object<string, HighScore[]>, statistics: Statistics}} [league] every
 *   arena's best of all time per player count, and the league's statistics
 * @property {string} [error]
 */

/**
 * `/game`'s `welcome` on connect: who the player is, the world, their robot's camera, the cameras'
 * states and the game now (arena/hub/game_push.py `welcome`).
 * @typedef {object} Welcome
 * @property {string} player
 * @property {string} robot
 * @property {GameWorld | null} world
 * @property {CameraInfo | null} camera
 * @property {Object<string, string>} cameras each camera's status
 * @property {GameSnapshot | null} snapshot
 * @property {GameSummary | null} summary
 */

/**
 * The video relay's `video` on `/game` and `/operator`: a robot camera's stream status
 * (arena/hub/relay.py `_tell`).
 * @typedef {object} VideoStatus
 * @property {string} robot
 * @property {'connecting' | 'streaming' | 'offline' | 'no camera'} status
 * @property {string} reason
 * @property {string} hint the reason in plain words
 */

/**
 * The relay's `camera_info` (and `/game`'s `welcome.camera`): what a viewer needs to draw over a
 * robot's video at its size (arena/hub/camera_info.py `camera_info`).
 * @typedef {object} CameraInfo
 * @property {string} robot
 * @property {number} width
 * @property {number} height
 * @property {object | null} intrinsics null with `reason` when there is no usable calibration
 * @property {string} reason
 * @property {{forward: number, right: number, height: number, pitch: number}} mount
 * @property {number} latency_s
 */

export {};
