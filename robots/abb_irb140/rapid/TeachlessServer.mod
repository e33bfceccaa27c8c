MODULE TeachlessServer
  ! The controller side of the teachless serial protocol (docs/protocol.md): reads request
  ! lines from the serial channel, checks their CRC-32 and grammar, executes them with
  ! MoveL / MoveAbsJ / MoveC, keeps a path buffer, and enforces a work zone and speed cap of
  ! its own. Stop and wait: one request at a time; a repeated sequence number is answered
  ! from the cached reply and never executed twice. RobotWare 6 (dnum bit functions).
  ! Written from the RAPID reference manual's syntax; checked by rapidchecker; not yet run
  ! on a controller.
  !
  ! Every motion is made by Move, and only after Execute has checked it: the pose in the
  ! work zone (a joint move's by the controller's own kinematics, CalcRobT), the speed under
  ! the caps (SP; VelSet caps the TCP of every move, joint moves too). Any error, in a check
  ! or in a motion, is answered ER by Serve's error handler and moves nothing more.

  ! ---- Cell limits: generated from scenes/abb_cell.toml by `teachless export rapid-server` ----
  ! (mm, mm/s, fraction of the joints' speed limits). Generate the module again for another
  ! cell; do not edit them here, or the PC's and the controller's limits differ.
  CONST num ZONE_MIN_X := 200;
  CONST num ZONE_MIN_Y := -450;
  CONST num ZONE_MIN_Z := 100;
  CONST num ZONE_MAX_X := 850;
  CONST num ZONE_MAX_Y := 450;
  CONST num ZONE_MAX_Z := 800;
  CONST num MAX_TCP_SPEED := 150;
  CONST num MAX_JOINT_FRACTION := 0.5;

  CONST num MAX_LINE := 80;
  CONST num BUFFER_CAPACITY := 200;
  CONST dnum CRC_POLY := 3988292384;
  CONST dnum CRC_ALL := 4294967295;

  ! Error codes of ER replies.
  CONST num ER_BAD_COMMAND := 1;
  CONST num ER_WORK_ZONE := 2;
  CONST num ER_SPEED_CAP := 3;
  CONST num ER_UNREACHABLE := 4;
  CONST num ER_MOVE_FAILED := 5;
  CONST num ER_BUFFER_FULL := 6;

  VAR iodev channel;
  PERS tooldata tTeach := [TRUE,[[0,0,150],[1,0,0,0]],[0.440,[-1.5455,0.0000,53.5455],[1,0,0,0],0,0,0]];
  VAR speeddata vTeach := [50,500,5000,1000];
  VAR zonedata zTeach := [TRUE,0,0,0,0,0,0];
  VAR num jointFraction := 0.1;

  ! The parsed request.
  VAR string reqSeq;
  VAR string reqCode;
  VAR dnum args{10};
  VAR num nArgs;

  ! The last request and its final reply (the idempotent retry's cache).
  VAR string lastSeq := "";
  VAR string lastBody := "";
  VAR string lastReply := "";

  ! The path buffer.
  VAR robtarget bufTo{BUFFER_CAPACITY};
  VAR robtarget bufVia{BUFFER_CAPACITY};
  VAR bool bufCircular{BUFFER_CAPACITY};
  VAR num nBuf := 0;
  VAR bool havePendingVia := FALSE;
  VAR robtarget pendingVia;

  ! The checked motion Execute hands to Move, and whether one is under way (for the
  ! error handler's reply).
  VAR robtarget moveTo;
  VAR jointtarget moveJoints;
  VAR bool moving := FALSE;
  ! Whether a reply is being written to the channel (a failure there is the channel's).
  VAR bool sending := FALSE;

  PROC main()
    VAR string line;
    ConfL \Off;
    ConfJ \Off;
    SingArea \Wrist;
    ! The TCP cap holds for every motion, whatever its speeddata.
    VelSet 100, MAX_TCP_SPEED;
    Open "COM1:", channel \Bin;
    ClearIOBuff channel;
    WHILE TRUE DO
      line := ReadLine();
      IF StrLen(line) > 0 THEN
        Serve line;
      ENDIF
    ENDWHILE
  ERROR
    ! The channel failed: close it, open it again, go on serving (no state is lost).
    Close channel;
    WaitTime 0.5;
    Open "COM1:", channel \Bin;
    ClearIOBuff channel;
    RETRY;
  ENDPROC

  ! Reads bytes until a whole line: a "$" (re)starts it, a newline ends it; a line that
  ! grows past MAX_LINE is dropped. Returns the text between "$" and the newline.
  FUNC string ReadLine()
    VAR num b;
    VAR string acc := "";
    VAR bool started := FALSE;
    WHILE TRUE DO
      b := ReadBin(channel \Time:=WAIT_MAX);
      IF b = 36 THEN
        acc := "";
        started := TRUE;
      ELSEIF b = 10 THEN
        IF started THEN
          RETURN acc;
        ENDIF
      ELSEIF started THEN
        IF StrLen(acc) >= MAX_LINE - 1 THEN
          started := FALSE;
          acc := "";
        ELSE
          acc := acc + ByteToStr(b \Char);
        ENDIF
      ENDIF
    ENDWHILE
  ENDFUNC

  ! CRC-32 (IEEE, reflected, polynomial EDB88320) of a string, bit by bit.
  FUNC dnum Crc32(string s)
    VAR dnum crc;
    VAR dnum b;
    crc := CRC_ALL;
    FOR i FROM 1 TO StrLen(s) DO
      b := NumToDnum(StrToByte(StrPart(s, i, 1) \Char));
      crc := BitXOrDnum(crc, b);
      FOR k FROM 1 TO 8 DO
        IF BitAndDnum(crc, 1) = 1 THEN
          crc := BitXOrDnum(BitRShDnum(crc, 1), CRC_POLY);
        ELSE
          crc := BitRShDnum(crc, 1);
        ENDIF
      ENDFOR
    ENDFOR
    RETURN BitXOrDnum(crc, CRC_ALL);
  ENDFUNC

  ! Eight upper-case hex digits.
  FUNC string Hex8(dnum v)
    VAR string out := "";
    VAR byte part;
    FOR i FROM 3 TO 0 STEP -1 DO
      part := DnumToNum(BitAndDnum(BitRShDnum(v, 8 * i), 255));
      out := out + ByteToStr(part \Hex);
    ENDFOR
    RETURN out;
  ENDFUNC

  ! Sends "$" + body + "*" + CRC + newline (the body fits: at most 70 characters).
  PROC Send(string body)
    sending := TRUE;
    WriteStrBin channel, "$" + body + "*" + Hex8(Crc32(body)) + "\0A";
    sending := FALSE;
  ENDPROC

  PROC SendNak()
    Send "?? NK";
  ENDPROC

  ! Splits and checks a line; FALSE when it is not a valid request.
  FUNC bool Parse(string line, INOUT string body)
    VAR num star;
    VAR num pos;
    VAR num next;
    VAR string token;
    VAR bool ok;
    VAR dnum value;
    star := StrFind(line, 1, "*");
    IF star > StrLen(line) OR StrLen(line) - star <> 8 THEN
      RETURN FALSE;
    ENDIF
    body := StrPart(line, 1, star - 1);
    IF Hex8(Crc32(body)) <> StrPart(line, star + 1, 8) THEN
      RETURN FALSE;
    ENDIF
    IF StrLen(body) < 5 THEN
      RETURN FALSE;
    ENDIF
    reqSeq := StrPart(body, 1, 2);
    reqCode := StrPart(body, 4, 2);
    nArgs := 0;
    pos := 7;
    WHILE pos <= StrLen(body) DO
      next := StrFind(body, pos, " ");
      token := StrPart(body, pos, next - pos);
      IF nArgs >= 10 THEN
        RETURN FALSE;
      ENDIF
      ok := StrToVal(token, value);
      IF NOT ok THEN
        RETURN FALSE;
      ENDIF
      nArgs := nArgs + 1;
      args{nArgs} := value;
      pos := next + 1;
    ENDWHILE
    RETURN TRUE;
  ENDFUNC

  ! Serves one line: a NAK for a line that fails its checks, the cached reply for a retry,
  ! else the request checked (Execute) and, when it is a motion, made (Move).
  PROC Serve(string line)
    VAR string body;
    VAR string reply;
    IF NOT Parse(line, body) THEN
      SendNak;
      RETURN;
    ENDIF
    IF reqSeq = lastSeq AND body = lastBody THEN
      ! A retry: the cached reply, nothing executed again.
      Send lastReply;
      RETURN;
    ENDIF
    moving := FALSE;
    reply := Execute();
    IF reply = "" THEN
      Send Reply("AK");
      moving := TRUE;
      Move;
      moving := FALSE;
      reply := Reply("DN");
    ENDIF
    Answer body, reply;
  ERROR
    IF sending THEN
      ! The channel failed: main opens it again and serves the line again (a motion that
      ! was made is answered from the cache then, never made twice).
      sending := FALSE;
      RAISE;
    ENDIF
    ! Any other error, in a check (a pose NOrient refuses, a joint target CalcRobT cannot
    ! take) or in a motion (unreachable, a joint limit, collision detection): the motion is
    ! given up, the answer is ER, and nothing moves until the next request.
    IF moving THEN
      StopMove;
      ClearPath;
      StartMove;
      VelSet 100, MAX_TCP_SPEED;
      IF reqCode = "MJ" THEN
        reply := ErrorReply(ER_UNREACHABLE);
      ELSE
        reply := ErrorReply(ER_MOVE_FAILED);
      ENDIF
    ELSE
      reply := ErrorReply(ER_BAD_COMMAND);
    ENDIF
    moving := FALSE;
    Answer body, reply;
    RETURN;
  ENDPROC

  ! Sends the final reply to a request, kept for its retries.
  PROC Answer(string body, string reply)
    lastSeq := reqSeq;
    lastBody := body;
    lastReply := reply;
    Send reply;
  ENDPROC

  ! The number in args{i}.
  FUNC num ArgNum(num i)
    VAR dnum a;
    a := args{i};
    RETURN DnumToNum(a);
  ENDFUNC

  ! A pose argument (x y z in um, q1..q4 x 1e6) starting at args{first}.
  FUNC robtarget PoseArg(num first)
    VAR robtarget p;
    p := CRobT(\Tool:=tTeach \WObj:=wobj0);
    p.trans.x := ArgNum(first) / 1000;
    p.trans.y := ArgNum(first + 1) / 1000;
    p.trans.z := ArgNum(first + 2) / 1000;
    p.rot.q1 := ArgNum(first + 3) / 1000000;
    p.rot.q2 := ArgNum(first + 4) / 1000000;
    p.rot.q3 := ArgNum(first + 5) / 1000000;
    p.rot.q4 := ArgNum(first + 6) / 1000000;
    p.rot := NOrient(p.rot);
    RETURN p;
  ENDFUNC

  FUNC bool InZone(robtarget p)
    RETURN p.trans.x >= ZONE_MIN_X AND p.trans.x <= ZONE_MAX_X AND p.trans.y >= ZONE_MIN_Y AND p.trans.y <= ZONE_MAX_Y AND p.trans.z >= ZONE_MIN_Z AND p.trans.z <= ZONE_MAX_Z;
  ENDFUNC

  FUNC string Reply(string code)
    RETURN reqSeq + " " + code;
  ENDFUNC

  FUNC string ErrorReply(num code)
    RETURN reqSeq + " ER " + NumToStr(code, 0);
  ENDFUNC

  ! Checks and executes the parsed request. Returns the final reply's body, or "" for a
  ! motion that passed every check (its target in moveTo or moveJoints): Serve makes it.
  FUNC string Execute()
    VAR robtarget p;
    VAR jointtarget j;
    VAR string out;
    TEST reqCode
    CASE "PI":
      RETURN Reply("OK");
    CASE "ST":
      RETURN Reply("OK 0 " + NumToStr(nBuf, 0));
    CASE "SS":
      StopMove;
      ClearPath;
      StartMove;
      nBuf := 0;
      havePendingVia := FALSE;
      RETURN Reply("OK");
    CASE "TL":
      IF nArgs <> 7 RETURN ErrorReply(ER_BAD_COMMAND);
      tTeach.tframe.trans.x := ArgNum(1) / 1000;
      tTeach.tframe.trans.y := ArgNum(2) / 1000;
      tTeach.tframe.trans.z := ArgNum(3) / 1000;
      tTeach.tframe.rot.q1 := ArgNum(4) / 1000000;
      tTeach.tframe.rot.q2 := ArgNum(5) / 1000000;
      tTeach.tframe.rot.q3 := ArgNum(6) / 1000000;
      tTeach.tframe.rot.q4 := ArgNum(7) / 1000000;
      tTeach.tframe.rot := NOrient(tTeach.tframe.rot);
      RETURN Reply("OK");
    CASE "SP":
      IF nArgs <> 2 RETURN ErrorReply(ER_BAD_COMMAND);
      IF ArgNum(1) / 10 > MAX_TCP_SPEED OR ArgNum(2) / 1000 > MAX_JOINT_FRACTION THEN
        RETURN ErrorReply(ER_SPEED_CAP);
      ENDIF
      vTeach.v_tcp := ArgNum(1) / 10;
      jointFraction := ArgNum(2) / 1000;
      RETURN Reply("OK");
    CASE "ZN":
      IF nArgs <> 1 RETURN ErrorReply(ER_BAD_COMMAND);
      zTeach.finep := ArgNum(1) = 0;
      zTeach.pzone_tcp := ArgNum(1) / 1000;
      zTeach.pzone_ori := ArgNum(1) / 1000;
      zTeach.zone_ori := 0.1;
      RETURN Reply("OK");
    CASE "ML":
      IF nArgs <> 7 RETURN ErrorReply(ER_BAD_COMMAND);
      p := PoseArg(1);
      IF NOT InZone(p) RETURN ErrorReply(ER_WORK_ZONE);
      moveTo := p;
      RETURN "";
    CASE "MJ":
      IF nArgs <> 6 RETURN ErrorReply(ER_BAD_COMMAND);
      j := CJointT();
      j.robax.rax_1 := ArgNum(1) / 100000;
      j.robax.rax_2 := ArgNum(2) / 100000;
      j.robax.rax_3 := ArgNum(3) / 100000;
      j.robax.rax_4 := ArgNum(4) / 100000;
      j.robax.rax_5 := ArgNum(5) / 100000;
      j.robax.rax_6 := ArgNum(6) / 100000;
      ! Where the joint move ends, by the controller's own kinematics.
      p := CalcRobT(j, tTeach \WObj:=wobj0);
      IF NOT InZone(p) RETURN ErrorReply(ER_WORK_ZONE);
      moveJoints := j;
      RETURN "";
    CASE "GP":
      p := CRobT(\Tool:=tTeach \WObj:=wobj0);
      out := NumToStr(Round(p.trans.x * 1000), 0) + " " + NumToStr(Round(p.trans.y * 1000), 0);
      out := out + " " + NumToStr(Round(p.trans.z * 1000), 0);
      out := out + " " + NumToStr(Round(p.rot.q1 * 1000000), 0) + " " + NumToStr(Round(p.rot.q2 * 1000000), 0);
      out := out + " " + NumToStr(Round(p.rot.q3 * 1000000), 0) + " " + NumToStr(Round(p.rot.q4 * 1000000), 0);
      RETURN Reply("OK " + out);
    CASE "GJ":
      j := CJointT();
      out := DnumToStr(NumToDnum(j.robax.rax_1) * 100000, 0) + " " + DnumToStr(NumToDnum(j.robax.rax_2) * 100000, 0);
      out := out + " " + DnumToStr(NumToDnum(j.robax.rax_3) * 100000, 0) + " " + DnumToStr(NumToDnum(j.robax.rax_4) * 100000, 0);
      out := out + " " + DnumToStr(NumToDnum(j.robax.rax_5) * 100000, 0) + " " + DnumToStr(NumToDnum(j.robax.rax_6) * 100000, 0);
      RETURN Reply("OK " + out);
    CASE "BC":
      nBuf := 0;
      havePendingVia := FALSE;
      RETURN Reply("OK 0");
    CASE "BL":
      RETURN BufferPose();
    CASE "BV":
      RETURN BufferPose();
    CASE "BE":
      RETURN BufferPose();
    CASE "BR":
      IF nBuf = 0 OR havePendingVia RETURN ErrorReply(ER_BAD_COMMAND);
      RETURN "";
    DEFAULT:
      RETURN ErrorReply(ER_BAD_COMMAND);
    ENDTEST
  ENDFUNC

  ! BL, BV, BE: a pose for the path buffer, checked against the work zone before it is kept
  ! (BR runs only checked poses).
  FUNC string BufferPose()
    VAR robtarget p;
    IF nArgs <> 7 RETURN ErrorReply(ER_BAD_COMMAND);
    p := PoseArg(1);
    IF NOT InZone(p) RETURN ErrorReply(ER_WORK_ZONE);
    IF nBuf >= BUFFER_CAPACITY RETURN ErrorReply(ER_BUFFER_FULL);
    IF reqCode = "BV" THEN
      IF havePendingVia RETURN ErrorReply(ER_BAD_COMMAND);
      pendingVia := p;
      havePendingVia := TRUE;
    ELSEIF reqCode = "BE" THEN
      IF NOT havePendingVia RETURN ErrorReply(ER_BAD_COMMAND);
      nBuf := nBuf + 1;
      bufVia{nBuf} := pendingVia;
      bufTo{nBuf} := p;
      bufCircular{nBuf} := TRUE;
      havePendingVia := FALSE;
    ELSE
      IF havePendingVia RETURN ErrorReply(ER_BAD_COMMAND);
      nBuf := nBuf + 1;
      bufTo{nBuf} := p;
      bufCircular{nBuf} := FALSE;
    ENDIF
    RETURN Reply("OK " + NumToStr(nBuf, 0));
  ENDFUNC

  ! Makes the motion Execute checked: ML to moveTo, MJ to moveJoints (at jointFraction of
  ! each axis's speed, the TCP capped), BR through the buffer. Errors go to Serve's handler.
  PROC Move()
    VAR robtarget via;
    VAR robtarget to;
    IF reqCode = "ML" THEN
      MoveL moveTo, vTeach, fine, tTeach \WObj:=wobj0;
    ELSEIF reqCode = "MJ" THEN
      ! The joint speed as a fraction of each axis's maximum (an override of vmax), the TCP
      ! never faster than the cap.
      VelSet jointFraction * 100, MAX_TCP_SPEED;
      MoveAbsJ moveJoints, vmax, fine, tTeach \WObj:=wobj0;
      VelSet 100, MAX_TCP_SPEED;
    ELSEIF reqCode = "BR" THEN
      FOR i FROM 1 TO nBuf DO
        via := bufVia{i};
        to := bufTo{i};
        IF i = nBuf THEN
          IF bufCircular{i} THEN
            MoveC via, to, vTeach, fine, tTeach \WObj:=wobj0;
          ELSE
            MoveL to, vTeach, fine, tTeach \WObj:=wobj0;
          ENDIF
        ELSEIF bufCircular{i} THEN
          MoveC via, to, vTeach, zTeach, tTeach \WObj:=wobj0;
        ELSE
          MoveL to, vTeach, zTeach, tTeach \WObj:=wobj0;
        ENDIF
      ENDFOR
    ENDIF
  ENDPROC
ENDMODULE
